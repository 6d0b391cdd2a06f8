"""One process at a time in a run directory; a dead holder's lock is free again."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from rfl.learn.runlock import LOCK, RunInUseError, run_lock

HOLD = """\
import sys, time
from pathlib import Path
from rfl.learn.runlock import run_lock
with run_lock(Path(sys.argv[1])):
    print("locked", flush=True)
    time.sleep(60)
"""


def test_a_second_holder_is_refused_naming_the_first_and_the_lock_frees_after(tmp_path):
    refused = pytest.raises(RunInUseError, match=f"in use by another process .*pid {os.getpid()}")
    with run_lock(tmp_path), refused, run_lock(tmp_path):
        pass
    with run_lock(tmp_path):  # released at the end of the block
        pass
    assert (tmp_path / LOCK).exists()


def test_the_lock_of_a_process_killed_with_sigkill_is_free(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunInUseError, match=f"pid {holder.pid}"), run_lock(tmp_path):
            pass
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait()
    deadline = time.monotonic() + 10
    while True:
        try:
            with run_lock(tmp_path):
                break
        except RunInUseError:
            assert time.monotonic() < deadline, "the dead holder's lock was not released"
            time.sleep(0.05)


def test_train_refuses_a_run_directory_in_use_before_writing_anything(tmp_path):
    from rfl.config import compose_config
    from rfl.run import train

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    with run_lock(run_dir), pytest.raises(RunInUseError):
        train(compose_config(["residual=hybrid", "scale=smoke"]), run_dir, progress=False)
    assert sorted(p.name for p in run_dir.iterdir()) == [LOCK]


def test_a_file_system_without_flock_warns_and_runs_unlocked(tmp_path, monkeypatch, capsys):
    import errno
    import fcntl

    def no_flock(fd, operation):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_flock)
    entered = False
    with run_lock(tmp_path):
        entered = True
    assert entered
    assert "cannot lock" in capsys.readouterr().err
