"""The local parallel launcher (``hydra/launcher=rfl_local``, the default of ``rfl.run -m``).

Every job runs as its own process, ``python -m rfl.run <its overrides>
hydra.run.dir=<its run dir>``, exactly the single run a user could relaunch by hand, with
its stdout and stderr in ``<run dir>/job.log``. A job that raises, is killed or crashes the
interpreter ends as a failed job; the other jobs go on (joblib's pool ends the whole sweep
when one worker dies). Finished jobs (``DONE`` with the same config hash) are skipped. When
all jobs have ended the launcher prints and writes ``sweep_summary.txt`` naming every failed
job, and Hydra exits 1 if any failed.

The sweep divides the cores this process may use (:func:`rfl.cores.available_cores`) among
its jobs: ``n_jobs`` jobs run at once (default: the cores over ``scale.workers``, or over
:data:`rfl.cores.CORES_PER_SWEEP_JOB` where ``scale.workers`` is null), each pinned to its own
share of the cores, so that a run's ``scale.workers: null`` starts one episode worker per
core of its share.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.utils import JobReturn, JobStatus
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig

from rfl.cores import CORES_PER_SWEEP_JOB, available_cores, split_cores
from rfl.sweep.jobs import (
    JOB_LOG,
    SweepJob,
    SweepProgress,
    failure_line,
    format_duration,
    job_returns,
    plan_jobs,
    select_int,
    skip_finished,
)


@dataclass
class RflLocalLauncherConf:
    """``hydra/launcher=rfl_local``.

    Attributes:
        n_jobs: jobs at once; null: one process per core (``cpu_count // scale.workers``).
        module: the Hydra app each job runs as ``python -m <module>``.
        poll_s: how often the launcher looks at its running jobs, in s.
        heartbeat_s: between two lines naming the running jobs, in s (0: none).
    """

    _target_: str = "hydra_plugins.rfl_launchers.rfl_launchers.RflLocalLauncher"
    n_jobs: int | None = None
    module: str = "rfl.run"
    poll_s: float = 0.2
    heartbeat_s: float = 300.0


@dataclass
class _Running:
    job: SweepJob
    process: subprocess.Popen
    log: Any
    start: float
    resumed: bool
    """The run had a checkpoint when the job started."""
    cores: tuple[int, ...] = ()
    """The cores the job is pinned to (its share of the sweep's)."""


def _pin(cores: tuple[int, ...]):
    """A ``preexec_fn`` that pins the job (and the episode workers it starts) to ``cores``."""
    if not cores or not hasattr(os, "sched_setaffinity"):
        return None
    return lambda: os.sched_setaffinity(0, cores)


class SweepInterrupted(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, a scheduler) arrived; stops the sweep like Ctrl-C."""


def _terminated(signum: int, frame: object) -> None:
    raise SweepInterrupted(f"signal {signal.Signals(signum).name}")


INTERRUPTED_EXIT = {"SIGINT": 130, "SIGTERM": 143}
"""The shell's exit status for a process ended by that signal (128 + its number)."""


def _signal_group(process: subprocess.Popen, sig: signal.Signals) -> None:
    """Send ``sig`` to the job's process group (the run and its episode workers)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, sig)


def quote_override_value(value: str) -> str:
    """``value`` as a quoted Hydra override value (paths hold ``=`` and ``,``)."""
    return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _reason(returncode: int, log_path: Path) -> str:
    """Why a job process ended badly: its signal or exit status and its log's last line."""
    if returncode < 0:
        try:
            cause = f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            cause = f"killed by signal {-returncode}"
    else:
        cause = f"exit status {returncode}"
    try:
        last = failure_line(log_path.read_text(errors="replace"))
    except OSError:
        last = ""
    return f"{cause}: {last}; log {log_path}" if last else f"{cause}; log {log_path}"


class RflLocalLauncher(Launcher):
    """Runs a sweep's jobs as separate processes, ``n_jobs`` at once (see module doc)."""

    def __init__(
        self,
        n_jobs: int | None = None,
        module: str = "rfl.run",
        poll_s: float = 0.2,
        heartbeat_s: float = 300.0,
    ):
        if n_jobs is not None and n_jobs < 1:
            raise ValueError(f"hydra.launcher.n_jobs must be >= 1 or null, got {n_jobs}")
        self.n_jobs, self.module, self.poll_s = n_jobs, module, poll_s
        self.heartbeat_s = heartbeat_s
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None

    def setup(
        self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig
    ) -> None:
        self.config, self.hydra_context = config, hydra_context

    def parallel_jobs(self) -> int:
        """``n_jobs``, or the available cores over each run's ``scale.workers`` (over
        :data:`rfl.cores.CORES_PER_SWEEP_JOB` where it is null)."""
        if self.n_jobs is not None:
            return self.n_jobs
        assert self.config is not None
        per_job = select_int(self.config, "scale.workers", CORES_PER_SWEEP_JOB)
        return max(1, len(available_cores()) // max(1, per_job))

    def command(self, job: SweepJob) -> list[str]:
        """The job's command line (the run it makes is the same as a sweep job's)."""
        return [
            sys.executable,
            "-m",
            self.module,
            *job.overrides,
            f"hydra.run.dir={quote_override_value(str(job.run_dir))}",
            f"hydra.job.num={job.index}",
        ]

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        assert self.config is not None and self.hydra_context is not None
        jobs = plan_jobs(
            self.hydra_context, self.config, [list(o) for o in job_overrides], initial_job_idx
        )
        parallel = self.parallel_jobs()
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        print(
            f"[sweep] {len(jobs)} jobs in {sweep_dir}, {parallel} at once "
            f"(logs: <run dir>/{JOB_LOG})",
            file=sys.stderr,
            flush=True,
        )
        progress = SweepProgress(len(jobs), parallel, sys.stderr)
        status, pending = skip_finished(jobs, progress)
        running: list[_Running] = []
        shares = split_cores(available_cores(), parallel)  # one per concurrently running job
        last_beat = time.monotonic()
        previous = signal.signal(signal.SIGTERM, _terminated)
        try:
            while pending or running:
                while pending and len(running) < parallel:
                    taken = {r.cores for r in running}
                    share = next(c for c in shares if c not in taken) if shares else ()
                    running.append(self._start(pending.pop(0), share))
                time.sleep(self.poll_s)
                now = time.monotonic()
                if self.heartbeat_s and now - last_beat >= self.heartbeat_s:
                    last_beat = now
                    names = ", ".join(
                        f"#{r.job.index} {r.job.label} ({format_duration(now - r.start)})"
                        for r in running
                    )
                    print(f"{progress.line()}; running: {names}", file=sys.stderr, flush=True)
                for item in list(running):
                    code = item.process.poll()
                    if code is None:
                        continue
                    item.log.close()
                    running.remove(item)
                    log_path = item.job.run_dir / JOB_LOG
                    ok = code == 0 and item.job.is_finished()
                    reason = "" if ok else _reason(code, log_path)
                    if code == 0 and not ok:
                        reason = f"exit status 0 but no DONE marker; log {log_path}"
                    seconds = time.monotonic() - item.start
                    progress.end(item.job, ok, seconds, reason, resumed=item.resumed)
                    status[item.job.index] = JobStatus.COMPLETED if ok else JobStatus.FAILED
        except KeyboardInterrupt as stop:
            # Ctrl-C or SIGTERM: stop the jobs and say how to go on, without a traceback.
            self._stop(running)
            name = "SIGTERM" if isinstance(stop, SweepInterrupted) else "SIGINT"
            print(
                f"[sweep] interrupted by {name}: stopped {len(running)} running jobs; "
                "run the same command again to resume (finished jobs are skipped, "
                "stopped ones go on from their checkpoints)",
                file=sys.stderr,
                flush=True,
            )
            raise SystemExit(INTERRUPTED_EXIT[name]) from None
        except BaseException:
            self._stop(running)
            raise
        finally:
            signal.signal(signal.SIGTERM, previous)
        progress.write_summary(sweep_dir)
        return job_returns(jobs, status, progress)

    def _start(self, job: SweepJob, cores: tuple[int, ...] = ()) -> _Running:
        resumed = job.has_checkpoint()
        job.run_dir.mkdir(parents=True, exist_ok=True)
        log = open(job.run_dir / JOB_LOG, "a")  # noqa: SIM115  (closed when the job ends)
        log.write(f"$ {' '.join(self.command(job))}\n")
        log.flush()
        process = subprocess.Popen(
            self.command(job),
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # its own process group: stopping it stops its workers
            preexec_fn=_pin(cores),
        )
        return _Running(job, process, log, time.monotonic(), resumed, cores)

    @staticmethod
    def _stop(running: list[_Running]) -> None:
        """Interrupted: stop the running jobs (they resume from their checkpoints)."""
        for item in running:
            _signal_group(item.process, signal.SIGTERM)
        deadline = time.monotonic() + 10.0
        for item in running:
            try:
                item.process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal_group(item.process, signal.SIGKILL)
                item.process.wait()
            item.log.close()
