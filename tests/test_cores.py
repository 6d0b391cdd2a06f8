"""Cores: a run's default worker count and how a local sweep shares the cores among jobs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rfl.config import compose_config
from rfl.cores import available_cores, episode_workers, split_cores

REPO = Path(__file__).resolve().parents[1]
# Stands in for `python -m rfl.run` in a sweep job: records the cores it may run on.
AFFINITY = """\
import os, sys, time
seed = [a for a in sys.argv if a.startswith("seed=")][0]
with open(os.environ["RFL_TEST_AFFINITY"], "a") as f:
    f.write(seed + " " + ",".join(map(str, sorted(os.sched_getaffinity(0)))) + "\\n")
time.sleep(3)  # both jobs run at once
"""


def test_workers_default_to_the_cores_this_process_may_use():
    assert available_cores() == tuple(sorted(os.sched_getaffinity(0)))
    assert episode_workers(None) == len(os.sched_getaffinity(0))
    assert episode_workers(3) == 3 and episode_workers(0) == 0
    for scale in ("quick", "paper"):
        assert compose_config([f"scale={scale}"]).scale.workers is None
    assert compose_config(["scale=smoke"]).scale.workers == 1


def test_a_run_pinned_to_one_core_starts_one_worker():
    code = "from rfl.cores import episode_workers; print(episode_workers(None))"
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        preexec_fn=lambda: os.sched_setaffinity(0, {min(os.sched_getaffinity(0))}),
        check=True,
    )
    assert done.stdout.strip() == "1"


@pytest.mark.parametrize(
    ("cores", "parts", "groups"),
    [
        ((0, 1), 1, [(0, 1)]),
        ((0, 1), 2, [(0,), (1,)]),
        ((0, 1, 2, 3, 4), 2, [(0, 1, 2), (3, 4)]),
        ((4, 5), 3, [(4,), (5,), (4,)]),
    ],
)
def test_split_cores(cores, parts, groups):
    assert split_cores(cores, parts) == groups


def test_a_local_sweep_pins_each_running_job_to_its_own_share(tmp_path):
    (tmp_path / "rfl_test_affinity.py").write_text(AFFINITY)
    record = tmp_path / "affinity.txt"
    env = {
        **os.environ,
        "RFL_TEST_AFFINITY": str(record),
        "PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")])),
    }
    subprocess.run(
        [
            sys.executable,
            "-m",
            "rfl.run",
            "-m",
            "seed=0,1",
            "hydra.launcher.module=rfl_test_affinity",
            "hydra.launcher.n_jobs=2",
            f"hydra.sweep.dir={tmp_path / 'sweep'}",
        ],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )  # the jobs write no DONE marker, so the sweep reports them failed: not the point here
    seen = dict(line.split() for line in record.read_text().splitlines())
    shares = [",".join(map(str, g)) for g in split_cores(available_cores(), 2)]
    assert sorted(seen.values()) == sorted(shares)
