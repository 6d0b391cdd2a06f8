"""Sweeps on a real single-node Slurm (``hydra/launcher=rfl_submitit_slurm``, ``scale=smoke``).

The ``slurm`` tests run ``python -m rfl.run -m experiment=fig5_contact scale=smoke ...``
against the cluster of ``tests/cluster/slurm_local.sh`` (2 CPUs, one job per CPU): a sweep of
2 jobs, its relaunch, a ``scontrol requeue`` and a preemption (no user signal) of running
jobs, a time limit with ``--signal``, a crashing job. The requeued and preempted runs are
compared with the uninterrupted ones of the 2-job sweep: the same config and seed, so the
same metrics.
The other tests unit-test the reading of Slurm's states.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from rfl.sweep.jobs import SUMMARY
from rfl.sweep.slurm import (
    ATTEMPT_MARK,
    SlurmState,
    failure_reason,
    is_final,
    parse_sacct,
)

REPO = Path(__file__).resolve().parents[2]
# 192 training episodes, an evaluation point every 48: about 70 s of episodes (three times
# the 23 s that 64 took) after a start of about 15 s, one job per core of a 2-core x86 CPU.
# Its first checkpoint comes after one episode (the controller alone's evaluation); from
# there it must still run when Slurm acts on an interruption, up to about 36 s later: a
# requeue kills it KillWait (5 s) after SIGTERM; a preemption, submitted once the requeue
# has taken effect, ends the GraceTime (5 s) at slurmctld's next periodic check (8-16 s
# after the preemption began, measured) and then waits KillWait. With 64 episodes a
# preempted run once ended within its grace time and never resumed. A time-limit signal
# comes at the next check (every 30 s): that test trains longer still (SIGNAL_RUN_EPISODES).
SMOKE = [
    "experiment=fig5_contact",
    "scale=smoke",
    "scale.train_episodes=192",
    "scale.eval_interval=48",
    "scale.zero_shot_episodes=1",
]
LAUNCHER = [
    "hydra/launcher=rfl_submitit_slurm",
    "hydra.launcher.cpus_per_task=1",
    "hydra.launcher.mem_gb=2",
    "hydra.launcher.poll_s=2",
]
IGNORED = ["wall_s"]  # the only column of metrics.csv that a resumed run may change
SIGNAL_RUN_EPISODES = 320
"""Training episodes of the run that the time-limit signal interrupts: it must still run
when the signal comes, 30-60 s after its first checkpoint (192 episodes take about 70 s)."""


def slurm_test(test):
    """Marks a test ``slurm`` (it needs the cluster) and ``slow`` (minutes)."""
    return pytest.mark.slow(pytest.mark.slurm(test))


def sweep_command(sweep_dir: Path, *overrides: str) -> list[str]:
    """The sweep's command line; ``overrides`` replace the defaults above of the same key."""
    merged = {o.partition("=")[0]: o for o in [*SMOKE, *LAUNCHER, *overrides]}
    return [
        sys.executable,
        "-m",
        "rfl.run",
        "-m",
        *merged.values(),
        f"hydra.sweep.dir={sweep_dir}",
    ]


# The sweeps' timeouts only guard against a hang: they are sized for a slow 2-core CPU that
# the Slurm jobs share with another test worker (pytest-xdist), where a 4-job sweep (2 waves)
# took more than 600 s.
def run_sweep(env: dict[str, str], sweep_dir: Path, *overrides: str, timeout: float = 1500):
    return subprocess.run(
        sweep_command(sweep_dir, *overrides),
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def slurm(env: dict[str, str], *command: str) -> str:
    return subprocess.run(
        list(command), env=env, capture_output=True, text=True, check=True, timeout=60
    ).stdout


def array_id(sweep_dir: Path) -> str:
    """The Slurm job array of the sweep's (last) submission."""
    names = [p.name for p in (sweep_dir / ".submitit").iterdir()]
    return max((n.split("_")[0] for n in names if re.fullmatch(r"\d+_\d+", n)), key=int)


def final_states(env: dict[str, str], job: str, duplicates: bool = False) -> list[str]:
    """``sacct`` states of a job (every attempt with ``duplicates``)."""
    flags = ["-D"] if duplicates else []
    out = slurm(env, "sacct", "-X", "-n", "-P", *flags, "-o", "JobID,State", "-j", job)
    return [line.split("|")[1] for line in out.splitlines() if line.split("|")[0] == job]


def run_seconds(env: dict[str, str], job: str) -> int:
    """How long a running job has run (``squeue``'s ``[H:]M:SS``)."""
    text = slurm(env, "squeue", "-h", "-j", job, "-o", "%M").strip()
    seconds = 0
    for part in text.split(":"):
        seconds = seconds * 60 + int(part)
    return seconds


def job_log(sweep_dir: Path, job: str) -> str:
    folder = sweep_dir / ".submitit" / job
    return "".join(p.read_text(errors="replace") for p in sorted(folder.glob("*_log.*")))


def metrics(run_dir: Path) -> pd.DataFrame:
    return pd.read_csv(run_dir / "metrics.csv").drop(columns=IGNORED)


def assert_resumed_like(run: Path, reference: Path, log: str) -> None:
    """The run resumed from a checkpoint and ended with the reference's metrics."""
    resumed = re.findall(r"\[rfl\.run\] resuming at training episode (\d+)", log)
    assert resumed, log[-3000:]
    assert (run / "DONE").is_file()
    pd.testing.assert_frame_equal(metrics(run), metrics(reference))
    assert "episode worker" not in log and "BrokenPipeError" not in log, log[-3000:]


def wait_for(predicate, seconds: float, what: str, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + seconds
    while not predicate():
        assert proc.poll() is None, f"the sweep ended before {what}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.5)


@pytest.fixture(scope="module")
def baseline(slurm_cluster, tmp_path_factory) -> Path:
    """A sweep of 2 jobs (seed 0 x hybrid, hybrid_fixed), none interrupted: the references
    of the requeue and preemption test, which interrupts the same two runs."""
    sweep = tmp_path_factory.mktemp("baseline") / "sweep"
    start = time.monotonic()
    done = run_sweep(slurm_cluster, sweep, "seed=0")
    print(f"2-job sweep: {time.monotonic() - start:.0f} s", file=sys.stderr)
    assert done.returncode == 0, (done.stdout + done.stderr)[-4000:]
    return sweep


@slurm_test
def test_a_sweep_of_two_jobs_finishes_with_results_and_figures(slurm_cluster, baseline):
    job = array_id(baseline)
    states = [
        line.split("|")
        for line in slurm(
            slurm_cluster, "sacct", "-X", "-n", "-P", "-o", "JobID,State", "-j", job
        ).splitlines()
    ]
    assert sorted(states) == [[f"{job}_{i}", "COMPLETED"] for i in range(2)], states
    table = pd.read_csv(baseline / "results.csv")
    assert table["run_id"].nunique() == 2
    assert (baseline / "figures" / "fig5.png").is_file()
    assert "failed jobs: none" in (baseline / SUMMARY).read_text()


@slurm_test
def test_a_relaunch_skips_the_finished_runs(slurm_cluster, baseline):
    before = sorted(p.name for p in (baseline / ".submitit").iterdir())
    done = run_sweep(slurm_cluster, baseline, "seed=0", timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stderr.count("finished before (DONE); skipped") == 2, done.stderr[-3000:]
    assert "submitted" not in done.stderr
    assert sorted(p.name for p in (baseline / ".submitit").iterdir()) == before


@slurm_test
def test_scontrol_requeue_and_a_preemption_resume_and_the_sweep_ends_collected(
    slurm_cluster, baseline, tmp_path
):
    """Job 0 is requeued by ``scontrol requeue``; job 1 is preempted (``PreemptMode=REQUEUE``,
    a grace time, no user signal) by a job of the ``urgent`` partition that needs both CPUs.
    Slurm signals every process of both jobs with SIGTERM; both end COMPLETED."""
    env = slurm_cluster
    sweep = tmp_path / "sweep"
    runs = [sweep / "both" / "hybrid" / "seed0", sweep / "both" / "hybrid_fixed" / "seed0"]
    log = (tmp_path / "sweep.log").open("w")
    proc = subprocess.Popen(
        sweep_command(sweep, "seed=0"), cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT
    )
    urgent = ""
    try:
        checkpointed = lambda: all((r / "checkpoint.pt").is_file() for r in runs)  # noqa: E731
        wait_for(checkpointed, 240, "the runs' first checkpoints", proc)
        assert not any((r / "DONE").exists() for r in runs), "a run ended before its interruption"
        job = array_id(sweep)
        requeued, preempted = f"{job}_0", f"{job}_1"
        slurm(env, "scontrol", "requeue", requeued)
        wait_for(lambda: final_states(env, requeued)[:1] != ["RUNNING"], 60, "the requeue", proc)
        urgent = slurm(
            env,
            "sbatch",
            "--parsable",
            "-p",
            "urgent",
            "-c",
            "2",
            "-o",
            "/dev/null",
            "--wrap",
            "sleep 1",
        ).strip()
        code = proc.wait(timeout=1200)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()
    output = (tmp_path / "sweep.log").read_text()
    assert code == 0, output[-4000:]
    assert final_states(env, requeued) == ["COMPLETED"]
    assert final_states(env, preempted) == ["COMPLETED"]
    assert "REQUEUED" in final_states(env, requeued, duplicates=True)
    assert "PREEMPTED" in final_states(env, preempted, duplicates=True)
    assert final_states(env, urgent) == ["COMPLETED"]
    assert "(2 finished, 0 failed, 0 skipped)" in output
    assert (sweep / "results.csv").is_file(), output[-3000:]
    for run, job_id in zip(runs, [requeued, preempted], strict=True):
        reference = baseline / run.relative_to(sweep)
        log_text = job_log(sweep, job_id)
        assert f"[rfl.run] {run.parent.name}-both-" in log_text  # job 0 hybrid, 1 hybrid_fixed
        assert f"{ATTEMPT_MARK} 2 of job {job_id}" in log_text, log_text[-3000:]
        assert_resumed_like(run, reference, log_text)


@slurm_test
def test_a_time_limit_with_signal_requeues_and_resumes_and_a_crash_fails(slurm_cluster, tmp_path):
    """Seed 1's limit is cut to 1-2 minutes ahead once it has a checkpoint (``scontrol
    update``), so Slurm's ``--signal=USR2@90`` comes at its next time-limit check: submitit's
    handler requeues it (a timeout: limits of 10 minutes or less make every signal one) and
    it resumes. Seed 2 crashes: FAILED in sacct, named in the summary; the sweep exits 1.

    The signal comes 30-60 s after the first checkpoint, so seed 1 trains
    :data:`SIGNAL_RUN_EPISODES` episodes (minutes on one core), not the baseline's 192; its
    uninterrupted reference runs beside it, outside Slurm, on the other core."""
    env = slurm_cluster
    sweep = tmp_path / "sweep"
    run = sweep / "both" / "hybrid" / "seed1"
    log = (tmp_path / "sweep.log").open("w")
    length = f"scale.train_episodes={SIGNAL_RUN_EPISODES}"
    overrides = ["seed=1,2", "variant=hybrid", "inject_faults.crash_seeds=[2]", length]
    limits = ["hydra.launcher.timeout_min=5", "hydra.launcher.signal_delay_s=90"]
    reference = tmp_path / "reference"
    settings = [*SMOKE, "seed=1", *overrides[1:], "scale.workers=1", f"hydra.run.dir={reference}"]
    merged = {o.partition("=")[0]: o for o in settings}  # the later value of a key wins
    reference_proc = subprocess.Popen(
        [sys.executable, "-m", "rfl.run", *merged.values()],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    proc = subprocess.Popen(
        sweep_command(sweep, *overrides, *limits, "hydra.launcher.max_num_timeout=3"),
        cwd=REPO,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    try:
        wait_for(lambda: (run / "checkpoint.pt").is_file(), 240, "the first checkpoint", proc)
        assert not (run / "DONE").exists(), "the run ended before its time limit"
        job = array_id(sweep)
        timed_out, crashed = f"{job}_0", f"{job}_1"
        # 60-120 s left: at most the signal's 90 s plus Slurm's 30 s check interval, so the
        # next check sends it, and more than that interval, so no check kills the job first
        minutes = run_seconds(env, timed_out) // 60 + 2
        slurm(env, "scontrol", "update", f"JobId={timed_out}", f"TimeLimit={minutes}")
        wait_for(lambda: "Requeued job" in job_log(sweep, timed_out), 90, "the signal", proc)
        # Its next attempt gets 15 minutes (a requeued job keeps its time limit): with 5, on
        # a CPU shared with two more jobs, every attempt timed out in turn until submitit
        # stopped requeueing (max_num_timeout) and the job FAILED.
        slurm(env, "scontrol", "update", f"JobId={timed_out}", "TimeLimit=15")
        code = proc.wait(timeout=1500)
        assert reference_proc.wait(timeout=1500) == 0, "the reference run failed"
    finally:
        for p in (proc, reference_proc):
            if p.poll() is None:
                p.kill()
                p.wait()
        log.close()
    output = (tmp_path / "sweep.log").read_text()
    assert code == 1, output[-4000:]
    assert final_states(env, crashed) == ["FAILED"]
    assert final_states(env, timed_out) == ["COMPLETED"]
    assert "REQUEUED" in final_states(env, timed_out, duplicates=True)
    summary = (sweep / SUMMARY).read_text()
    assert "(1 finished, 1 failed, 0 skipped)" in summary
    assert re.search(r"^  #1 seed=2$", summary, re.MULTILINE), summary
    assert "RuntimeError: inject_faults.crash_seeds: seed 2 crashes on purpose" in summary
    assert f"(Slurm FAILED, exit 1); job {crashed} (FAILED)" in summary, summary
    assert "#0 seed=1" not in summary
    log_text = job_log(sweep, timed_out)
    assert "Caught signal SIGUSR2" in log_text and "this job is timed-out" in log_text
    assert f"{ATTEMPT_MARK} 2 of job {timed_out}" in log_text, log_text[-3000:]
    assert_resumed_like(run, reference, log_text)


# ---- unit tests: Slurm's states and failure reasons ---------------------------------------


def test_sacct_lines_give_each_task_its_state():
    text = (
        "12_[2-3%2]|PENDING|0:0\n"
        "12_0|RUNNING|0:0\n"
        "12_1|CANCELLED by 0|0:15\n"
        "12_1.batch|CANCELLED|0:15\n"
        "13|OUT_OF_MEMORY|0:125\n"
    )
    states = parse_sacct(text)
    assert set(states) == {"12_0", "12_1", "12_2", "12_3", "13"}
    assert states["12_2"].name == states["12_3"].name == "PENDING"
    assert states["12_1"] == SlurmState("CANCELLED", "CANCELLED by 0", "0:15")
    assert states["13"].name == "OUT_OF_MEMORY"


@pytest.mark.parametrize(
    ("state", "final"),
    [
        ("PENDING", False),
        ("RUNNING", False),
        ("REQUEUED", False),
        ("PREEMPTED", False),
        ("COMPLETING", False),
        ("COMPLETED", True),
        ("FAILED", True),
        ("CANCELLED", True),
        ("TIMEOUT", True),
        ("OUT_OF_MEMORY", True),
        ("NODE_FAIL", True),
    ],
)
def test_a_result_is_final_only_in_a_final_slurm_state(state, final):
    assert is_final(SlurmState(state, state)) is final


def test_the_failure_reason_is_the_last_attempt_s_error_and_slurm_s_final_state():
    log = (
        f"{ATTEMPT_MARK} 1 of job 7_4 on vm\n"
        "RuntimeError: episode worker 123 died (exit -15)\n"
        f"{ATTEMPT_MARK} 2 of job 7_4 on vm\n"
        "[rfl.run] resuming at training episode 8\n"
        "Traceback (most recent call last):\n"
        "ValueError: bad thing\n"
        "srun: error: vm: task 0: Exited with exit code 1\n"
    )
    reason = failure_reason(SlurmState("FAILED", "FAILED", "1:0"), log)
    assert reason == "ValueError: bad thing (Slurm FAILED, exit 1)"
    killed = f"{ATTEMPT_MARK} 1 of job 7_4 on vm\nsrun: error: vm: task 0: Killed\n"
    assert failure_reason(SlurmState("FAILED", "FAILED", "0:9"), killed) == (
        "srun: error: vm: task 0: Killed (Slurm FAILED, killed by SIGKILL)"
    )
    cancelled = f"{ATTEMPT_MARK} 1 of job 7_4 on vm\n"
    assert failure_reason(SlurmState("CANCELLED", "CANCELLED by 0", "0:0"), cancelled) == (
        "Slurm CANCELLED by 0"
    )
    assert failure_reason(SlurmState("NODE_FAIL", "NODE_FAIL", "0:0"), "") == "Slurm NODE_FAIL"


def test_the_launcher_waits_while_slurm_may_still_run_a_job(tmp_path, monkeypatch, capsys):
    """REQUEUED, PENDING, RUNNING and (for a while) PREEMPTED jobs have not ended, whatever
    result file an earlier attempt left; COMPLETED with DONE is finished; FAILED names the
    last attempt's error and Slurm's state."""
    from types import SimpleNamespace

    from omegaconf import OmegaConf

    import rfl.sweep.slurm as slurm_module
    from rfl.sweep.jobs import SweepJob
    from rfl.sweep.slurm import RflSlurmLauncher

    jobs, handles = {}, {}
    for index in range(5):
        run_dir = tmp_path / f"seed{index}"
        run_dir.mkdir()
        jobs[index] = SweepJob(index, [f"seed={index}"], run_dir, "abc", OmegaConf.create({}))
        jobs[index].label = f"seed={index}"
        log = tmp_path / f"9_{index}_0_log.err"
        log.write_text(f"{ATTEMPT_MARK} 1 of job 9_{index} on vm\nValueError: boom {index}\n")
        handles[index] = SimpleNamespace(job_id=f"9_{index}", paths=SimpleNamespace(stderr=log))
    (jobs[3].run_dir / "DONE").write_text("abc\nseed 3\n")
    states = {
        "9_0": SlurmState("REQUEUED", "REQUEUED"),
        "9_1": SlurmState("PENDING", "PENDING"),
        "9_2": SlurmState("PREEMPTED", "PREEMPTED"),
        "9_3": SlurmState("COMPLETED", "COMPLETED"),
        "9_4": SlurmState("FAILED", "FAILED", "1:0"),
    }
    monkeypatch.setattr(slurm_module, "sacct_states", lambda ids: states)
    clock = [1000.0]
    monkeypatch.setattr(slurm_module.time, "monotonic", lambda: clock[0])
    launcher = RflSlurmLauncher(poll_s=0.1, submitit_folder=str(tmp_path / "%j"), timeout_min=1)
    ended = launcher._ended(jobs, dict(handles))
    assert set(ended) == {3, 4}
    assert ended[3] == (True, "")
    ok, reason = ended[4]
    assert not ok
    assert reason.startswith("ValueError: boom 4 (Slurm FAILED, exit 1); job 9_4 (FAILED); log ")
    err = capsys.readouterr().err
    assert "#0 seed=0: job 9_0 REQUEUED by Slurm" in err
    assert "#2 seed=2: job 9_2 PREEMPTED by Slurm" in err
    # Still PREEMPTED long after: not requeued (PreemptMode=CANCEL), so it has ended.
    clock[0] += slurm_module.PREEMPTED_FINAL_S + 1
    waiting = {i: handles[i] for i in (0, 1, 2)}
    ended = launcher._ended(jobs, waiting)
    assert set(ended) == {2}
    assert ended[2][1].startswith("ValueError: boom 2 (Slurm PREEMPTED); job 9_2 (PREEMPTED)")


def test_without_sacct_no_state_is_known_and_the_launcher_waits(monkeypatch):
    from rfl.sweep.slurm import sacct_states

    monkeypatch.setenv("PATH", "/nonexistent")
    assert sacct_states({"12"}) == {}
