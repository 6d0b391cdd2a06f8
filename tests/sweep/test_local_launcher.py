"""The local sweep launcher (``hydra/launcher=rfl_local``): failures, skips, reruns, progress.

The slow test runs real sweeps of ``python -m rfl.run -m`` at a budget of a few seconds a
job; the others unit-test the bookkeeping of :mod:`rfl.sweep.jobs` and :mod:`rfl.sweep.local`.
"""

from __future__ import annotations

import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from rfl.sweep.jobs import (
    SUMMARY,
    SweepJob,
    SweepJobError,
    SweepProgress,
    failure_line,
    format_duration,
    sweep_failed,
)
from rfl.sweep.local import _reason, quote_override_value

REPO = Path(__file__).resolve().parents[2]
# A run of a few seconds: one training episode per env, one evaluation episode a point.
TINY = [
    "scale=smoke",
    "scale.train_episodes=2",
    "scale.eval_interval=2",
    "scale.eval_episodes=1",
    "scale.zero_shot_episodes=1",
    "scale.final_eval_episodes=1",
    "scale.n_train_envs=1",
    "scale.n_eval_envs=1",
    "scale.critic_warmup_episodes=0",
    "scale.episodes_per_update=1",
]
# Every job of every launch below writes to <sweep>/fixed/seed<n>, whatever its overrides,
# so that a launch with a changed value finds the earlier run in its directory.
FIXED_SUBDIR = "hydra.sweep.subdir=fixed/seed${seed}"
# Stands in for `python -m rfl.run` in a sweep job: SIGKILLs itself as job seed=3, else runs
# rfl.run (hydra.launcher.module=<this module>, found through PYTHONPATH).
KILLER = """\
import os, runpy, signal, sys
if "seed=3" in sys.argv[1:]:
    os.kill(os.getpid(), signal.SIGKILL)
runpy.run_module("rfl.run", run_name="__main__", alter_sys=True)
"""


def run_sweep(
    sweep_dir: Path, *overrides: str, env: dict[str, str] | None = None
) -> tuple[subprocess.CompletedProcess, float]:
    """``python -m rfl.run -m <overrides> <TINY> hydra.sweep.dir=<sweep_dir>``; its wall time."""
    start = time.monotonic()
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "rfl.run",
            "-m",
            *TINY,
            *overrides,
            FIXED_SUBDIR,
            f"hydra.sweep.dir={sweep_dir}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    return done, time.monotonic() - start


def failed_labels(summary: str) -> set[str]:
    """The labels (``seed=1``) of the jobs a sweep summary lists as FAILED."""
    if "FAILED jobs" not in summary:
        return set()
    section = summary.split("FAILED jobs", 1)[1]
    return set(re.findall(r"^  #\d+ (.+)$", section, flags=re.MULTILINE))


def stamp(path: Path) -> tuple[str, int]:
    return path.read_text(), path.stat().st_mtime_ns


@pytest.mark.slow
def test_a_sweep_survives_failed_jobs_skips_finished_ones_and_reruns_changed_ones(tmp_path):
    from rfl.config import compose_config
    from rfl.learn.provenance import config_hash

    sweep = tmp_path / "sweep"
    runs = sweep / "fixed"
    (tmp_path / "rfl_test_killer.py").write_text(KILLER)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")])),
    }

    # 1. Seed 1 raises, seed 3 is SIGKILLed: both fail, seeds 0 and 2 finish.
    first, _ = run_sweep(
        sweep,
        "seed=0,1,2,3",
        "inject_faults.crash_seeds=[1]",
        "hydra.launcher.module=rfl_test_killer",
        env=env,
    )
    output = first.stdout + first.stderr
    assert first.returncode != 0, output[-3000:]
    assert "#1 seed=1: FAILED" in first.stderr, first.stderr[-3000:]
    assert "crashes on purpose" in first.stderr
    assert "#3 seed=3: FAILED: killed by SIGKILL" in first.stderr
    # The failure ends in one line under the summary, not a traceback of Hydra's frames.
    assert "Traceback" not in first.stderr
    assert "2 of 4 sweep jobs failed: #1 seed=1; #3 seed=3\n" in first.stderr
    # The progress line, with an ETA while jobs remain, and none after the last.
    progress = [
        line for line in first.stderr.splitlines() if re.match(r"\[sweep\] \d+/4 ended", line)
    ]
    assert len(progress) == 4, first.stderr[-3000:]
    assert all("ETA" in line for line in progress[:-1]), progress
    assert "ETA" not in progress[-1]
    assert "(2 finished, 2 failed, 0 skipped)" in progress[-1]
    # The summary, printed and written to the sweep dir.
    summary = (sweep / SUMMARY).read_text()
    assert failed_labels(summary) == {"seed=1", "seed=3"}, summary
    assert "FAILED jobs (2)" in first.stderr
    assert str(runs / "seed1") in summary and str(runs / "seed1" / "job.log") in summary
    assert "killed by SIGKILL" in summary
    # The plan: every run the sweep was launched for (rfl.collect finds one that is absent).
    plan = json.loads((sweep / "sweep_plan.json").read_text())["runs"]
    assert {run: entry["seed"] for run, entry in plan.items()} == {
        f"fixed/seed{s}": s for s in range(4)
    }
    for seed in (0, 2):
        assert (runs / f"seed{seed}" / "DONE").is_file()
        assert (runs / f"seed{seed}" / "metrics.csv").is_file()
    for seed in (1, 3):
        assert not (runs / f"seed{seed}" / "DONE").exists()
    assert "crashes on purpose" in (runs / "seed1" / "job.log").read_text()
    before = {s: stamp(runs / f"seed{s}" / "DONE") for s in (0, 2)}
    logs = {s: stamp(runs / f"seed{s}" / "job.log") for s in (0, 2)}

    # 2. The fault fixed, the same sweep again: only seed 1 runs, and finishes.
    second, _ = run_sweep(sweep, "seed=0,1,2")
    assert second.returncode == 0, (second.stdout + second.stderr)[-3000:]
    for seed in (0, 2):
        assert f"#{seed} seed={seed}: finished before (DONE); skipped" in second.stderr
        assert stamp(runs / f"seed{seed}" / "DONE") == before[seed]
        assert stamp(runs / f"seed{seed}" / "job.log") == logs[seed]  # not even started
    assert (runs / "seed1" / "DONE").is_file()
    assert "(1 finished, 0 failed, 2 skipped)" in second.stderr
    assert "failed jobs: none" in (sweep / SUMMARY).read_text()

    # 3. The same command once more: every job skipped, nothing written or started, exit 0.
    done1 = stamp(runs / "seed1" / "DONE")
    logs[1] = stamp(runs / "seed1" / "job.log")
    third, _ = run_sweep(sweep, "seed=0,1,2")
    assert third.returncode == 0, (third.stdout + third.stderr)[-3000:]
    assert third.stderr.count("finished before (DONE); skipped") == 3
    assert "(0 finished, 0 failed, 3 skipped)" in third.stderr
    assert stamp(runs / "seed1" / "DONE") == done1
    assert all(stamp(runs / f"seed{s}" / "DONE") == before[s] for s in (0, 2))
    # No job was even started (a started job appends its command line to its job.log).
    assert all(stamp(runs / f"seed{s}" / "job.log") == logs[s] for s in (0, 1, 2))

    # 4. A changed value in the same run dir: the job reruns; the old run is kept aside.
    old_hash, old_seed = before[0][0].split()[0], before[0][0].split()[2]
    assert old_seed == "0"  # DONE: the config hash, then the seed
    assert old_hash == config_hash(compose_config(TINY))
    fourth, _ = run_sweep(sweep, "seed=0", "algo.lr=0.001")
    assert fourth.returncode == 0, (fourth.stdout + fourth.stderr)[-3000:]
    assert "finished before (DONE); skipped" not in fourth.stderr
    new_hash = (runs / "seed0" / "DONE").read_text().split()[0]
    assert new_hash == config_hash(compose_config([*TINY, "algo.lr=0.001"])) != old_hash
    old_run = runs / ".superseded" / f"seed0-{old_hash}"
    assert (old_run / "DONE").read_text().split()[0] == old_hash
    assert (old_run / "metrics.csv").is_file() and (old_run / "checkpoint.pt").is_file()
    # The message names the key that changed.
    log = (runs / "seed0" / "job.log").read_text()
    assert "the config changed (algo.lr 0.0003 -> 0.001): moved the old run" in log
    assert stamp(runs / "seed2" / "DONE") == before[2]  # not part of this sweep


# ---- unit tests of the bookkeeping ------------------------------------------------------


def test_reason_names_the_signal_of_a_killed_job_and_its_log_line(tmp_path):
    log = tmp_path / "job.log"
    log.write_text("Traceback (most recent call last):\n  File x\nRuntimeError: boom\n")
    assert _reason(-signal.SIGKILL, log) == f"killed by SIGKILL: RuntimeError: boom; log {log}"
    assert _reason(-signal.SIGSEGV, log).startswith("killed by SIGSEGV: ")
    assert _reason(1, log) == f"exit status 1: RuntimeError: boom; log {log}"
    missing = tmp_path / "none.log"
    assert _reason(-200, missing) == f"killed by signal 200; log {missing}"
    assert _reason(137, missing) == f"exit status 137; log {missing}"


def test_failure_line_picks_the_last_exception_or_error_line():
    traceback = (
        "[rfl.run] episode 0/8\n"
        "Traceback (most recent call last):\n"
        '  File "a.py", line 1, in <module>\n'
        "ValueError: first\n"
        "\nDuring handling of the above exception, another exception occurred:\n\n"
        "rfl.errors.ConfigError: config key 'scale.train_episodes': must be >= 1, got 0\n"
        "Set the environment variable HYDRA_FULL_ERROR=1 for a complete stack trace.\n"
    )
    assert failure_line(traceback).startswith("rfl.errors.ConfigError: config key")
    assert failure_line("a\nerror: config key 'x': bad\n") == "error: config key 'x': bad"
    assert failure_line("KeyboardInterrupt: \n") == "KeyboardInterrupt:"
    hydra_tail = "last words\nSet the environment variable HYDRA_FULL_ERROR=1 for more.\n"
    assert failure_line(hydra_tail) == "last words"
    assert failure_line("  \n\n") == ""


@pytest.mark.parametrize(
    ("seconds", "text"),
    [
        (0, "0s"),
        (-3, "0s"),
        (59.4, "59s"),
        (59.6, "1m00s"),
        (75, "1m15s"),
        (3599, "59m59s"),
        (3600, "1h00m"),
        (3725, "1h02m"),
        (90061, "25h01m"),
    ],
)
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


def _job(index: int) -> SweepJob:
    return SweepJob(
        index=index,
        overrides=[f"seed={index}"],
        run_dir=Path(f"/runs/seed{index}"),
        config_hash="abc",
        sweep_config=OmegaConf.create({}),
        label=f"seed={index}",
    )


def test_progress_line_estimates_the_time_left_from_the_jobs_ended_so_far(tmp_path):
    stream = io.StringIO()
    progress = SweepProgress(total=5, parallel=2, stream=stream)
    assert "ETA" not in progress.line()  # nothing has ended: nothing to estimate from
    progress.skip(_job(0))
    assert "ETA" not in progress.line()  # a skipped job says nothing about the time a job takes
    progress.end(_job(1), ok=True, seconds=10.0)
    # 3 jobs left, 2 at once: two more rounds of 10 s.
    assert progress.line().startswith("[sweep] 2/5 ended (1 finished, 0 failed, 1 skipped)")
    assert progress.line().endswith(", ETA 20s")
    progress.end(_job(2), ok=False, seconds=50.0, reason="exit status 1: boom")
    # 2 left, 2 at once, mean 30 s.
    assert progress.line().endswith(", ETA 30s")
    progress.end(_job(3), ok=True, seconds=30.0)
    progress.end(_job(4), ok=True, seconds=30.0)
    assert progress.line().startswith("[sweep] 5/5 ended (3 finished, 1 failed, 1 skipped)")
    assert "ETA" not in progress.line()
    printed = stream.getvalue()
    assert "[sweep] #0 seed=0: finished before (DONE); skipped" in printed
    assert "[sweep] #2 seed=2: FAILED: exit status 1: boom" in printed
    assert printed.count(", ETA ") == 3  # printed after each end but the last

    path = progress.write_summary(tmp_path / "sweep")
    summary = path.read_text()
    assert path == tmp_path / "sweep" / SUMMARY
    assert summary.startswith("sweep: 5/5 ended (3 finished, 1 failed, 1 skipped)")
    assert failed_labels(summary) == {"seed=2"}
    assert "run dir: /runs/seed2" in summary and "reason:  exit status 1: boom" in summary
    error = sweep_failed(progress)
    assert isinstance(error, SweepJobError)
    assert str(error) == "1 of 5 sweep jobs failed: #2 seed=2"


def test_a_sweep_without_failures_says_so():
    progress = SweepProgress(total=1, parallel=4, stream=io.StringIO())
    progress.end(_job(0), ok=True, seconds=1.0)
    assert progress.summary().endswith("failed jobs: none")
    assert sweep_failed(progress) is None


def test_run_dirs_with_commas_and_quotes_survive_the_override_parser():
    from hydra.core.override_parser.overrides_parser import OverridesParser

    path = "/tmp/a=1,b='2'/seed0"
    override = OverridesParser.create().parse_override(
        f"hydra.run.dir={quote_override_value(path)}"
    )
    assert override.value() == path


SLEEPER = """\
import os, subprocess, sys, time
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(300)"])
with open(os.environ["RFL_TEST_PIDS"], "a") as f:
    f.write(f"{os.getpid()} {child.pid}\\n")
time.sleep(300)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split()[2] == "Z")  # a zombie is gone


@pytest.mark.slow
def test_sigterm_stops_the_sweep_and_every_process_of_its_running_jobs(tmp_path):
    (tmp_path / "rfl_test_sleeper.py").write_text(SLEEPER)
    pids = tmp_path / "pids.txt"
    env = {
        **os.environ,
        "RFL_TEST_PIDS": str(pids),
        "PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")])),
    }
    sweep = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rfl.run",
            "-m",
            "seed=0,1",
            "hydra.launcher.module=rfl_test_sleeper",
            "hydra.launcher.n_jobs=2",
            f"hydra.sweep.dir={tmp_path / 'sweep'}",
        ],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not pids.exists() or len(pids.read_text().split()) < 4):
        time.sleep(0.2)
    started = [int(p) for p in pids.read_text().split()]
    assert len(started) == 4 and all(_alive(p) for p in started)
    sweep.send_signal(signal.SIGTERM)
    _, err = sweep.communicate(timeout=30)
    assert sweep.returncode == 143, err  # 128 + SIGTERM, as a shell reports it
    assert "interrupted by SIGTERM: stopped 2 running jobs" in err
    assert "run the same command again to resume" in err
    assert "Traceback" not in err, err
    time.sleep(0.5)
    assert not [p for p in started if _alive(p)], "a job or its child outlived the sweep"


def test_progress_from_rate_counts_time_so_far_per_job_ended(monkeypatch):
    """Slurm: a job's time from submission includes its queue wait, so the ETA is the
    elapsed time per ended job times the jobs left."""
    clock = iter([100.0, 160.0, 160.0])
    monkeypatch.setattr("rfl.sweep.jobs.time.monotonic", lambda: next(clock))
    progress = SweepProgress(total=4, parallel=4, stream=io.StringIO(), from_rate=True)
    progress.durations = [60.0]  # one job ended after 60 s: 3 left at 60 s each
    progress.finished = 1
    assert progress.line().endswith(", ETA 3m00s")


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["seed=0,1", "scale.train_episodes=0"],
            "error: config key 'scale.train_episodes': must be >= 1, got 0 (sweep job: seed=0 "
            "scale.train_episodes=0)",
        ),
        (
            ["algo.gamma=0.99,1.5"],
            "error: config key 'algo.gamma': must be in (0, 1], got 1.5 (sweep job: "
            "algo.gamma=1.5)",
        ),
        (
            ["residual=hybrid,hybird"],
            "error: config key 'residual': no option 'hybird'; options: effort, "
            "effort_preinsert, hybrid, joint_feedback, joint_feedback_preinsert, none, "
            "pose_feedback, scratch, wrench (sweep jobs with residual=hybird)",
        ),
        (
            ["residual=hybrid,residual_schema"],
            "error: config key 'residual': 'residual_schema' is the group's schema, not an "
            "option; options: effort, effort_preinsert, hybrid, joint_feedback, "
            "joint_feedback_preinsert, none, pose_feedback, scratch, wrench (sweep job: "
            "residual=residual_schema)",
        ),
    ],
)
def test_a_bad_value_fails_the_sweep_before_any_job_runs(tmp_path, overrides, message):
    """Exit 2, one line naming the key and the job, no traceback."""
    sweep = tmp_path / "sweep"
    done = subprocess.run(
        [sys.executable, "-m", "rfl.run", "-m", *overrides, f"hydra.sweep.dir={sweep}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == message
    assert "Traceback" not in done.stdout + done.stderr
    assert not list(sweep.rglob("job.log"))  # no job was started
    assert not (sweep / "sweep_plan.json").exists()


def test_a_resumed_job_counts_for_the_eta_only_until_a_whole_job_has_ended():
    progress = SweepProgress(total=4, parallel=1, stream=io.StringIO())
    progress.end(_job(0), ok=True, seconds=10.0, resumed=True)  # only its last part ran
    assert progress.line().endswith(", ETA 30s")  # nothing better to go on yet
    progress.end(_job(1), ok=True, seconds=100.0)
    assert progress.line().endswith(", ETA 3m20s")  # 2 left x 100 s, not x 55 s


def test_a_job_knows_whether_it_will_resume(tmp_path):
    from rfl.learn.trainer import CHECKPOINT

    job = _job(0)
    job.run_dir = tmp_path / "seed0"
    assert not job.has_checkpoint()
    job.run_dir.mkdir()
    (job.run_dir / CHECKPOINT).write_bytes(b"")
    assert job.has_checkpoint()
