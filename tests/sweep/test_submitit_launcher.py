"""The submitit launchers (``hydra/launcher=rfl_submitit_local|rfl_submitit_slurm``).

``rfl_submitit_local`` runs the Slurm launcher's code path with submitit's local executor:
a failed task fails its submitit job, the sweep waits for every job and names the failed
ones, and a job signalled for preemption is requeued and resumes from its checkpoint.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import submitit
from hydra.core.utils import JobReturn, JobStatus
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import BaseSubmititLauncher
from submitit.local.local import LOCAL_REQUEUE_RETURN_CODE

from rfl.sweep import slurm
from rfl.sweep.jobs import SUMMARY
from rfl.sweep.slurm import RflSlurmLauncher, RflSubmititLocalLauncher
from tests.sweep.test_local_launcher import FIXED_SUBDIR, REPO, TINY, failed_labels

SUBMITIT_LOCAL = "hydra/launcher=rfl_submitit_local"


def sweep_command(sweep_dir: Path, *overrides: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "rfl.run",
        "-m",
        *TINY,
        *overrides,
        SUBMITIT_LOCAL,
        FIXED_SUBDIR,
        f"hydra.sweep.dir={sweep_dir}",
    ]


@pytest.mark.slow
def test_a_failed_task_fails_its_submitit_job_and_the_sweep_names_it(tmp_path):
    from submitit.local.local import LocalJob

    sweep = tmp_path / "sweep"
    done = subprocess.run(
        sweep_command(sweep, "seed=0,1", "inject_faults.crash_seeds=[1]"),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode != 0, (done.stdout + done.stderr)[-3000:]
    assert "#1 seed=1: FAILED: RuntimeError: inject_faults.crash_seeds" in done.stderr
    summary = (sweep / SUMMARY).read_text()
    assert failed_labels(summary) == {"seed=1"}, summary
    assert str(sweep / "fixed" / "seed1") in summary
    # The failed job's submitit result is an error, not a JobReturn with status FAILED.
    failed_id = re.search(r"; job (\w+) \(", summary).group(1)
    error = LocalJob(sweep / ".submitit" / "%j", failed_id).exception()
    assert isinstance(error, submitit.core.utils.FailedJobError)
    assert "crashes on purpose" in str(error)
    job_ids = {p.name for p in (sweep / ".submitit").iterdir() if p.name != "%j"}
    assert len(job_ids) == 2 and failed_id in job_ids
    (finished_id,) = job_ids - {failed_id}
    result = LocalJob(sweep / ".submitit" / "%j", finished_id).result()
    assert isinstance(result, JobReturn) and result.status is JobStatus.COMPLETED
    assert (sweep / "fixed" / "seed0" / "DONE").is_file()
    assert (sweep / "fixed" / "seed0" / "metrics.csv").is_file()
    assert not (sweep / "fixed" / "seed1" / "DONE").exists()


def _task_pids(sweep_dir: Path) -> list[int]:
    """The submitit task processes (``python -m submitit.core._submit``) of a sweep."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        words = [word.decode(errors="replace") for word in cmdline]
        if "submitit.core._submit" in words and any(str(sweep_dir) in w for w in words):
            pids.append(int(entry.name))
    return pids


LOSE_THE_EXIT = """
# The SystemExit of submitit's requeue lost in the code it interrupted (seen once in CI).
import submitit.core.job_environment as job_environment
import submitit.local.local as local

local.LocalJobEnvironment._requeue = lambda self, countdown: None
job_environment.SignalHandler._exit = lambda self: None
"""


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds the task process in /proc")
@pytest.mark.parametrize("exit_lost", [False, True], ids=["exits", "exit_lost"])
def test_a_preempted_job_is_requeued_and_resumes_from_its_checkpoint(tmp_path, exit_lost):
    sweep = tmp_path / "sweep"
    run = sweep / "fixed" / "seed0"
    env = dict(os.environ)
    if exit_lost:  # every process of the sweep imports it (sitecustomize)
        (tmp_path / "site").mkdir()
        (tmp_path / "site" / "sitecustomize.py").write_text(LOSE_THE_EXIT)
        env["PYTHONPATH"] = os.pathsep.join(
            filter(None, [str(tmp_path / "site"), env.get("PYTHONPATH")])
        )
    log = (tmp_path / "sweep.log").open("w")
    proc = subprocess.Popen(
        # Enough work after the signal to outlast REQUEUE_EXIT_GRACE_S (5 s) on a fast host.
        sweep_command(sweep, "seed=0", "scale.train_episodes=96", "scale.eval_interval=32"),
        cwd=REPO,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        # Wait for the checkpoint of the first evaluation point (the controller alone).
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if (run / "checkpoint.pt").is_file():
                break
            time.sleep(0.05)
        assert proc.poll() is None, (tmp_path / "sweep.log").read_text()[-3000:]
        (pid,) = _task_pids(sweep)
        assert not (run / "DONE").exists(), "the run finished before it could be preempted"
        # What Slurm (and LocalJob._interrupt) send on preemption or before the time limit.
        os.kill(pid, signal.SIGUSR2)
        code = proc.wait(timeout=240)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()
    output = (tmp_path / "sweep.log").read_text()
    assert code == 0, output[-3000:]
    (job_dir,) = [p for p in (sweep / ".submitit").iterdir() if p.name != "%j"]
    job_logs = "".join(p.read_text() for p in sorted(job_dir.glob("*_log.*")))
    assert "Calling checkpoint method" in job_logs
    assert ("Requeued job" in job_logs) != exit_lost
    assert ("exiting now" in job_logs) == exit_lost  # the fallback exit of exit_after
    assert re.search(r"\[rfl\.run\] resuming at training episode \d+", job_logs), job_logs[-3000:]
    assert (run / "DONE").is_file()
    import pandas as pd

    evals = pd.read_csv(run / "metrics.csv").query("split == 'eval'")["episode"]
    assert evals.is_unique and evals.max() == 96  # nothing lost or done twice
    assert "(1 finished, 0 failed, 0 skipped)" in output


# ---- unit tests ------------------------------------------------------------------------


def _launcher(cls: type) -> BaseSubmititLauncher:
    return cls(poll_s=0.1, submitit_folder="/tmp/unused/%j", timeout_min=1)


ARGS = (["seed=3"], "hydra.sweep.dir", 3, "job_id_for_3", {})


@pytest.mark.parametrize("cls", [RflSubmititLocalLauncher, RflSlurmLauncher])
def test_checkpoint_requeues_the_same_job_with_the_same_arguments(cls, monkeypatch):
    armed = []
    monkeypatch.setattr(slurm, "exit_after", lambda delay, code: armed.append((delay, code)))
    launcher = _launcher(cls)
    delayed = launcher.checkpoint(*ARGS)
    assert isinstance(delayed, submitit.helpers.DelayedSubmission)
    assert delayed.function is launcher
    assert delayed.args == ARGS and delayed.kwargs == {}
    # Only the local executor needs the fallback exit (Slurm kills a job it requeues).
    local = cls is RflSubmititLocalLauncher
    assert armed == ([(slurm.REQUEUE_EXIT_GRACE_S, LOCAL_REQUEUE_RETURN_CODE)] if local else [])


EXIT_AFTER_CHILD = """
import sys, time
from rfl.sweep.slurm import exit_after
exit_after(0.5, 144)
if sys.argv[1] == "swallow":  # code that loses the SystemExit of submitit's handler
    for _ in range(100):
        try:
            time.sleep(0.1)
        except BaseException:
            pass
"""


@pytest.mark.parametrize(("mode", "code"), [("swallow", 144), ("exit", 0)])
def test_exit_after_ends_a_process_that_did_not_exit_and_does_not_delay_one_that_does(mode, code):
    start = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-c", EXIT_AFTER_CHILD, mode], cwd=REPO, capture_output=True, text=True
    )
    assert done.returncode == code, done.stderr[-2000:]
    assert ("exiting now" in done.stderr) == (mode == "swallow")
    assert time.monotonic() - start < 8.0  # not the 10 s of the swallowing loop


@pytest.mark.parametrize("cls", [RflSubmititLocalLauncher, RflSlurmLauncher])
def test_the_submitit_job_raises_the_failed_task_s_exception(cls, monkeypatch):
    error = RuntimeError("the task failed")
    returned = {}

    def run_job(self, *args):  # the stock launcher's __call__: Hydra's run_job
        returned["args"] = args
        return returned["value"]

    monkeypatch.setattr(BaseSubmititLauncher, "__call__", run_job)
    launcher = _launcher(cls)
    returned["value"] = JobReturn(status=JobStatus.FAILED, _return_value=error)
    with pytest.raises(RuntimeError, match="the task failed") as info:
        launcher(*ARGS)
    assert info.value is error
    assert returned["args"] == ARGS
    ok = JobReturn(status=JobStatus.COMPLETED, _return_value=None)
    returned["value"] = ok
    assert launcher(*ARGS) is ok


def test_the_launcher_parameters_reach_submitit(tmp_path):
    launcher = RflSubmititLocalLauncher(
        poll_s=0.1,
        submitit_folder=str(tmp_path / "%j"),
        timeout_min=7,
        cpus_per_task=2,
        mem_gb=3,
        max_num_timeout=5,
    )
    executor = launcher._executor()
    assert isinstance(executor._executor, submitit.LocalExecutor)
    assert executor._executor.max_num_timeout == 5
    assert executor._executor.parameters["timeout_min"] == 7
    assert executor._executor.parameters["cpus_per_task"] == 2
    assert executor._executor.parameters["mem_gb"] == 3
    assert launcher.poll_s == 0.1
