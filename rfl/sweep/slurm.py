"""Slurm (and submitit-local) launchers: ``hydra/launcher=rfl_submitit_slurm|rfl_submitit_local``.

They are hydra-submitit-launcher's launchers with three changes:

- **A failed job is a failed job.** Hydra's ``run_job`` catches the task's exception and
  returns it, so the submitit process ends normally and Slurm records COMPLETED. Here the
  job re-raises it: the process exits non-zero, Slurm records FAILED, ``sacct`` shows it.
- **A sweep waits for all its jobs.** The stock launcher raises at the first failed job's
  result, before the others are read; here every job is waited for, a progress line with an
  ETA is printed as each ends, and the failure summary (``sweep_summary.txt``) names every
  failed job with its Slurm job id and log.
- **Slurm says when a job has ended.** On Slurm a job's result is final only once ``sacct``
  shows a final state: while it reports PENDING, RUNNING, REQUEUED or PREEMPTED the launcher
  waits (a requeue or preemption that Slurm starts itself, ``scontrol requeue`` or
  ``PreemptMode=REQUEUE``, is not a failure, and a result file of an earlier attempt is not
  the job's result). A failed job's reason is its last attempt's last exception line and
  Slurm's final state (CANCELLED, OUT_OF_MEMORY, NODE_FAIL, TIMEOUT, exit code or signal).
- **Bookkeeping.** Jobs whose run holds ``DONE`` with the same config hash are not
  submitted. On a timeout or preemption submitit calls ``checkpoint``, which requeues the
  same job (``max_num_timeout`` times); it resumes from the run's last checkpoint, since its
  run directory is derived from its overrides.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus
from hydra_plugins.hydra_submitit_launcher.config import LocalQueueConf, SlurmQueueConf
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import (
    LocalLauncher,
    SlurmLauncher,
)

from rfl.sweep.jobs import (
    SweepJob,
    SweepProgress,
    failure_line,
    job_returns,
    plan_jobs,
    skip_finished,
)


@dataclass
class RflSlurmConf(SlurmQueueConf):
    """``hydra/launcher=rfl_submitit_slurm``: hydra-submitit-launcher's Slurm keys.

    Defaults for one rfl run per job: ``cpus_per_task`` 2 (``scale.workers`` 2 at
    ``scale=paper``), 4 GB, 12 h, requeued up to 3 times on timeout or preemption.
    """

    _target_: str = "hydra_plugins.rfl_launchers.rfl_launchers.RflSlurmLauncher"
    cpus_per_task: int | None = 2
    mem_gb: int | None = 4
    timeout_min: int = 720
    max_num_timeout: int = 3
    poll_s: float = 10.0


@dataclass
class RflSubmititLocalConf(LocalQueueConf):
    """``hydra/launcher=rfl_submitit_local``: the Slurm path on this machine (tests, demos)."""

    _target_: str = "hydra_plugins.rfl_launchers.rfl_launchers.RflSubmititLocalLauncher"
    timeout_min: int = 60
    poll_s: float = 0.5


class FailingJobsMixin:
    """The changes above, over a hydra-submitit-launcher launcher class."""

    def __init__(self, poll_s: float = 10.0, **params: Any) -> None:
        super().__init__(**params)  # type: ignore[call-arg]
        self.poll_s = poll_s

    def __call__(self, *args: Any, **kwargs: Any) -> JobReturn:
        """Run in the submitit job: a failed task raises, so the job fails."""
        print(attempt_line(), file=sys.stderr, flush=True)
        result: JobReturn = super().__call__(*args, **kwargs)  # type: ignore[misc]
        if result.status is JobStatus.FAILED:
            raise result._return_value
        return result

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        config, context = self.config, self.hydra_context  # type: ignore[attr-defined]
        jobs = plan_jobs(context, config, [list(o) for o in job_overrides], initial_job_idx)
        sweep_dir = Path(str(config.hydra.sweep.dir))
        parallel = int(self.params.get("array_parallelism", len(jobs)) or len(jobs))  # type: ignore[attr-defined]
        progress = SweepProgress(len(jobs), min(parallel, len(jobs)), sys.stderr, from_rate=True)
        status, todo = skip_finished(jobs, progress)
        if todo:
            executor = self._executor()
            args = [
                (
                    job.overrides,
                    "hydra.sweep.dir",
                    job.index,
                    f"job_id_for_{job.index}",
                    Singleton.get_state(),
                )
                for job in todo
            ]
            submitted = executor.map_array(self, *zip(*args, strict=True))
            print(
                f"[sweep] submitted {len(todo)} jobs ({len(jobs) - len(todo)} finished before); "
                f"submitit folder {self.params['submitit_folder']}",  # type: ignore[attr-defined]
                file=sys.stderr,
                flush=True,
            )
            start = time.monotonic()
            waiting = dict(zip([job.index for job in todo], submitted, strict=True))
            by_index = {job.index: job for job in todo}
            while waiting:
                for index, (ok, reason) in self._ended(by_index, waiting).items():
                    del waiting[index]
                    progress.end(by_index[index], ok, time.monotonic() - start, reason)
                    status[index] = JobStatus.COMPLETED if ok else JobStatus.FAILED
                if waiting:
                    time.sleep(self.poll_s)
        progress.write_summary(sweep_dir)
        return job_returns(jobs, status, progress)

    def _ended(
        self, jobs: dict[int, SweepJob], waiting: dict[int, Any]
    ) -> dict[int, tuple[bool, str]]:
        """The waiting jobs that have ended: index -> (finished, why not).

        submitit's view (local executor): a job has ended once it wrote its result."""
        from submitit.core.utils import FailedJobError, UncompletedJobError

        ended = {}
        for index, handle in waiting.items():
            if not handle.done():
                continue
            job = jobs[index]
            try:
                handle.results()
                ok, reason = job.is_finished(), "no DONE marker"
            except (FailedJobError, UncompletedJobError) as error:
                ok, reason = False, failure_line(str(error)) or type(error).__name__
            if not ok:
                log = handle.paths.stderr
                reason = f"{reason}; job {handle.job_id} ({handle.state}); log {log}"
            ended[index] = (ok, reason)
        return ended

    def _executor(self) -> Any:
        """The submitit executor with this launcher's parameters (as the stock launcher)."""
        import submitit
        from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf
        from omegaconf import OmegaConf

        params = self.params  # type: ignore[attr-defined]
        kind = self._EXECUTOR  # type: ignore[attr-defined]
        init = {"folder": params["submitit_folder"]}
        if "max_num_timeout" in params:
            init[f"{kind}_max_num_timeout"] = params["max_num_timeout"]
        executor = submitit.AutoExecutor(cluster=kind, **init)
        base = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(
            **{
                (key if key in base else f"{kind}_{key}"): value
                for key, value in params.items()
                if key not in {"submitit_folder", "max_num_timeout"}
            }
        )
        return executor


class RflSlurmLauncher(FailingJobsMixin, SlurmLauncher):
    """Slurm: see the module doc. A job has ended when ``sacct`` says so (:func:`is_final`)."""

    def __init__(self, poll_s: float = 10.0, **params: Any) -> None:
        super().__init__(poll_s=poll_s, **params)
        self._seen: dict[int, str] = {}  # the last Slurm state printed for each job
        self._preempted_since: dict[int, float] = {}

    def _ended(
        self, jobs: dict[int, SweepJob], waiting: dict[int, Any]
    ) -> dict[int, tuple[bool, str]]:
        states = sacct_states({handle.job_id.split("_")[0] for handle in waiting.values()})
        now = time.monotonic()
        ended = {}
        for index, handle in waiting.items():
            job, state = jobs[index], states.get(handle.job_id)
            if state is None:
                continue  # not in the accounting yet (or sacct failed): wait
            self._report(job, handle.job_id, state)
            if state.name == "PREEMPTED":  # requeued soon, unless PreemptMode=CANCEL
                since = self._preempted_since.setdefault(index, now)
                if now - since < PREEMPTED_FINAL_S:
                    continue
            else:
                self._preempted_since.pop(index, None)
                if not is_final(state):
                    continue
            if state.name == "COMPLETED" and job.is_finished():
                ended[index] = (True, "")
                continue
            log = Path(handle.paths.stderr)
            text = log.read_text(errors="replace") if log.is_file() else ""
            reason = failure_reason(state, text)
            ended[index] = (False, f"{reason}; job {handle.job_id} ({state.name}); log {log}")
        return ended

    def _report(self, job: SweepJob, job_id: str, state: SlurmState) -> None:
        """Print a job's requeue or preemption (the sweep waits for it to run again)."""
        previous = self._seen.get(job.index)
        self._seen[job.index] = state.name
        if state.name != previous and state.name in {"REQUEUED", "PREEMPTED"}:
            print(
                f"[sweep] #{job.index} {job.label}: job {job_id} {state.name} by Slurm; "
                "waiting for it to run again",
                file=sys.stderr,
                flush=True,
            )


class RflSubmititLocalLauncher(FailingJobsMixin, LocalLauncher):
    """submitit's local executor (processes on this machine): see the module doc.

    On a preemption signal submitit's handler calls :meth:`checkpoint`, writes the requeue
    and raises ``SystemExit(144)`` in the main thread, wherever it is; the local executor
    starts the job again when the process exits with 144. Slurm kills a job it requeues;
    here nothing does, so :meth:`checkpoint` also arms :func:`exit_after`: a job still
    running :data:`REQUEUE_EXIT_GRACE_S` later (the ``SystemExit`` was lost in the code it
    interrupted, or its episode workers are still finishing their episodes) exits with 144
    then, without waiting for them (they end themselves when their pipe closes). The run's
    checkpoint and tables are written atomically, so the next attempt resumes from the last
    checkpoint either way. (A job past ``max_num_timeout``, which submitit does not requeue,
    is then started again too if it takes longer than :data:`REQUEUE_EXIT_GRACE_S` to exit,
    at most the local executor's 6 attempts in all: it resumes and goes on.)
    """

    def checkpoint(self, *args: Any, **kwargs: Any) -> Any:
        from submitit.local.local import LOCAL_REQUEUE_RETURN_CODE

        exit_after(REQUEUE_EXIT_GRACE_S, LOCAL_REQUEUE_RETURN_CODE)
        return super().checkpoint(*args, **kwargs)


REQUEUE_EXIT_GRACE_S = 5.0
"""How long a locally requeued job may take to exit by itself, in s."""


def exit_after(delay_s: float, code: int) -> threading.Timer:
    """End this process with ``code`` in ``delay_s`` seconds unless it has ended by then
    (a daemon timer: a normal exit is not delayed)."""

    def stop() -> None:
        print(
            f"[sweep] the job had not exited {delay_s:.0f} s after its requeue: exiting now",
            file=sys.stderr,
            flush=True,
        )
        os._exit(code)

    timer = threading.Timer(delay_s, stop)
    timer.daemon = True
    timer.start()
    return timer


# ---- Slurm's job states ------------------------------------------------------------------

WAITING_STATES = frozenset(
    {
        "",
        "UNKNOWN",
        "PENDING",
        "CONFIGURING",
        "RUNNING",
        "COMPLETING",
        "SUSPENDED",
        "RESIZING",
        "SIGNALING",
        "STAGE_OUT",
        "REQUEUED",
        "REQUEUE_FED",
        "REQUEUE_HOLD",
        "PREEMPTED",
    }
)
"""States after which Slurm may still run the job (again): its result is not final."""

PREEMPTED_FINAL_S = 300.0
"""A job that stays PREEMPTED this long, in s, was not requeued (``PreemptMode=CANCEL``)."""

ATTEMPT_MARK = "[sweep] start of attempt"
"""The first line of each attempt of a job in its stderr log (a requeued job appends)."""


def attempt_line() -> str:
    """``[sweep] start of attempt 2 of job 12_3 on node7`` (in the job; Slurm counts the
    restarts in ``SLURM_RESTART_COUNT``)."""
    import socket

    from submitit import JobEnvironment

    restarts = int(os.environ.get("SLURM_RESTART_COUNT", "0") or 0)
    try:
        job_id = JobEnvironment().job_id
    except RuntimeError:  # not in a submitit job (a unit test calling the launcher)
        job_id = "?"
    return f"{ATTEMPT_MARK} {restarts + 1} of job {job_id} on {socket.gethostname()}"


@dataclass(frozen=True)
class SlurmState:
    """One job's state in ``sacct``: ``name`` (``CANCELLED`` of ``CANCELLED by 0``), the
    whole ``text``, and ``exit_code`` as ``sacct`` prints it (``status:signal``)."""

    name: str
    text: str
    exit_code: str = "0:0"


def is_final(state: SlurmState) -> bool:
    """Whether Slurm is done with the job (COMPLETED, FAILED, CANCELLED, TIMEOUT,
    OUT_OF_MEMORY, NODE_FAIL, ...); REQUEUED, PENDING, RUNNING, PREEMPTED are not."""
    return state.name not in WAITING_STATES


def parse_sacct(text: str) -> dict[str, SlurmState]:
    """``sacct -X -n -P -o JobID,State,ExitCode`` -> {``"<array id>_<task>"``: state}.

    A pending array's range line (``12_[0-3%2]``) gives the state of each of its tasks."""
    from submitit.slurm.slurm import read_job_id

    states: dict[str, SlurmState] = {}
    for line in text.splitlines():
        fields = line.strip().split("|")
        if len(fields) < 3 or not fields[0] or "." in fields[0]:
            continue
        job_id, state_text, exit_code = fields[0], fields[1].strip(), fields[2].strip()
        state = SlurmState(state_text.split(" ")[0].upper(), state_text, exit_code)
        try:
            ids = read_job_id(job_id)
        except ValueError:
            continue
        for parts in ids:
            if len(parts) == 3:
                for task in range(int(parts[1]), int(parts[2]) + 1):
                    states[f"{parts[0]}_{task}"] = state
            else:
                states["_".join(parts[:2])] = state
    return states


SACCT_WARN_EVERY_S = 600.0
_SACCT_WARNED = [float("-inf")]  # when the last "sacct failed" line was printed


def sacct_states(array_ids: set[str]) -> dict[str, SlurmState]:
    """The current state of every task of these job arrays, from one ``sacct`` call
    (empty where ``sacct`` fails: the launcher then waits and asks again)."""
    if not array_ids:
        return {}
    command = ["sacct", "-X", "-n", "-P", "-o", "JobID,State,ExitCode"]
    for array_id in sorted(array_ids):
        command += ["-j", array_id]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=60, check=True)
    except (OSError, subprocess.SubprocessError) as error:
        now = time.monotonic()
        if now - _SACCT_WARNED[0] >= SACCT_WARN_EVERY_S:  # once in a while, not every poll
            _SACCT_WARNED[0] = now
            print(f"[sweep] sacct failed ({error}); asking again", file=sys.stderr, flush=True)
        return {}
    return parse_sacct(done.stdout)


def failure_reason(state: SlurmState, log_text: str) -> str:
    """Why a job failed: the last exception line of its last attempt's log (the run's own
    error), else that attempt's last line, then Slurm's final state and exit code or signal.

    e.g. ``RuntimeError: ... crashes on purpose (Slurm FAILED, exit 1)``,
    ``slurmstepd: error: *** JOB 7 ON vm CANCELLED AT ... *** (Slurm CANCELLED by 0)``."""
    attempt = log_text
    if ATTEMPT_MARK in log_text:
        attempt = log_text[log_text.rfind(ATTEMPT_MARK) :].partition("\n")[2]
    slurm = f"Slurm {state.text}"
    status, _, signum = state.exit_code.partition(":")
    if signum.isdigit() and int(signum):
        try:
            slurm += f", killed by {signal.Signals(int(signum)).name}"
        except ValueError:
            slurm += f", killed by signal {signum}"
    elif status.isdigit() and int(status):
        slurm += f", exit {status}"
    line = failure_line(attempt)
    return f"{line} ({slurm})" if line else slurm
