"""Episode worker processes (``rfl.learn.rollout._worker``) under a scheduler's signals.

Slurm signals every process of a job (SIGTERM on requeue, preemption and cancel; the
``--signal`` one, SIGUSR2, before the time limit); a terminal's Ctrl-C sends SIGINT to the
whole foreground group. The workers ignore these (their parent decides what a signal
means) and exit, quietly, when their parent dies.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
# The parent: a pool of one worker; runs one episode for each line it reads ("ran <n>").
PARENT = """\
import sys
from rfl.config import compose_config
from rfl.learn.rollout import EVAL, EpisodeJob, EpisodePool, EpisodeRunner

cfg = compose_config(["scale=smoke"])
weights = EpisodeRunner(cfg).model.state_dict()
pool = EpisodePool(cfg, 1)
job = EpisodeJob(EVAL, 0, 0, 0.0, 0.0, zero_policy=True)
print("worker", pool._procs[0].pid, flush=True)
for n, _ in enumerate(sys.stdin):
    pool.run(weights, [job])
    print("ran", n, flush=True)
"""
SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGUSR2)


def _alive(pid: int) -> bool:
    """Whether the process exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads /proc")
def test_workers_ignore_the_scheduler_s_signals_and_exit_with_their_parent(tmp_path):
    stderr = (tmp_path / "stderr.txt").open("w")
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT],
        cwd=REPO,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=stderr,
        text=True,
    )
    worker = 0
    try:
        line = parent.stdout.readline()
        assert line.startswith("worker "), (tmp_path / "stderr.txt").read_text()[-3000:]
        worker = int(line.split()[1])
        parent.stdin.write("go\n")
        parent.stdin.flush()
        assert parent.stdout.readline() == "ran 0\n"
        for signum in SIGNALS:  # while it waits for work
            os.kill(worker, signum)
        time.sleep(0.5)
        assert _alive(worker)
        parent.stdin.write("go\n")
        parent.stdin.flush()
        time.sleep(0.2)
        for signum in SIGNALS:  # while it runs an episode
            os.kill(worker, signum)
        assert parent.stdout.readline() == "ran 1\n"
        assert _alive(worker)
        parent.kill()  # as kill -9, or Slurm's SIGKILL of the job's main process
        parent.wait()
        deadline = time.monotonic() + 20
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(worker), "the worker outlived its parent"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        if worker and _alive(worker):
            os.kill(worker, signal.SIGKILL)
        stderr.close()
    errors = (tmp_path / "stderr.txt").read_text()
    assert "Traceback" not in errors and "Error" not in errors, errors[-3000:]
