"""Sweep bookkeeping shared by the launchers: which jobs to run, progress, the failure summary.

A sweep is a list of jobs, each a list of Hydra overrides. For each job the launcher composes
its config (as the job itself will), resolves its run directory
(``hydra.sweep.dir/hydra.sweep.subdir``) and its config hash
(:func:`rfl.learn.provenance.config_hash`). A job whose run directory holds a ``DONE``
marker with the same hash is finished and skipped; a marker with another hash means the
config changed and the job runs again (``rfl.run`` moves the old run aside first, see
:func:`rfl.sweep.supersede.supersede_stale_run`).
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobReturn, JobStatus, filter_overrides
from hydra.errors import CompactHydraException
from omegaconf import DictConfig, OmegaConf, open_dict

from rfl.errors import RflError

DONE = "DONE"  # the completion marker written by rfl.learn.trainer.Trainer
CHECKPOINT = "checkpoint.pt"  # rfl.learn.trainer.CHECKPOINT (not imported: torch)
JOB_LOG = "job.log"  # a locally launched job's stdout and stderr
SUMMARY = "sweep_summary.txt"  # the last sweep's outcome, in the sweep directory


class SweepJobError(CompactHydraException, RflError, RuntimeError):
    """A sweep job ended without finishing its run (non-zero exit, signal, exception).

    Compact: Hydra prints its message, not a traceback, under the summary that named the
    failed jobs (``HYDRA_FULL_ERROR=1`` shows the traceback)."""


@dataclass
class SweepJob:
    """One job of a sweep.

    Attributes:
        index: the job's number in the sweep (``hydra.job.num``).
        overrides: its Hydra overrides (the sweep's and the command line's).
        run_dir: where the job writes its run (``hydra.sweep.dir/hydra.sweep.subdir``).
        config_hash: the hash its ``DONE`` marker must hold for it to count as finished.
        sweep_config: the job's composed config, ``hydra`` node included.
    """

    index: int
    overrides: list[str]
    run_dir: Path
    config_hash: str
    sweep_config: DictConfig
    label: str = ""
    """The overrides that tell this job from the sweep's others (e.g. ``seed=3``)."""
    seed: int | None = None
    """The job's seed (its marker must name it); None: any."""

    def has_checkpoint(self) -> bool:
        """Whether the run directory holds a checkpoint (the job will resume from it)."""
        return (self.run_dir / CHECKPOINT).is_file()

    def is_finished(self) -> bool:
        """Whether the run directory holds a completion marker for this very config and seed."""
        from rfl.sweep.supersede import read_marker, recorded_identity

        marker = read_marker(self.run_dir / DONE)
        if marker is None or marker[0] != self.config_hash:
            return False
        return self.seed is None or recorded_identity(self.run_dir)[1] in (None, self.seed)

    def job_return(self, status: JobStatus, value: object = None) -> JobReturn:
        """A Hydra :class:`JobReturn` for this job (``value``: the exception if it failed)."""
        task_cfg = self.sweep_config.copy()
        with open_dict(task_cfg):
            hydra_cfg = task_cfg.pop("hydra")
        return JobReturn(
            overrides=self.overrides,
            cfg=task_cfg,
            hydra_cfg=hydra_cfg,
            working_dir=str(self.run_dir),
            task_name=str(hydra_cfg.job.name),
            status=status,
            _return_value=value,
        )


def plan_jobs(
    hydra_context: object, config: DictConfig, job_overrides: list[list[str]], first_index: int
) -> list[SweepJob]:
    """Compose and validate every job's config; resolve its run directory and config hash.

    A bad value in any job (``rfl.config.validate``) raises :class:`rfl.errors.ConfigError`
    naming the key and the job, before any job is launched or submitted.

    Args:
        hydra_context: the launcher's Hydra context (its ``config_loader`` composes jobs).
        config: the sweep's config, as given to the launcher's ``setup``.
        job_overrides: one list of override strings per job.
        first_index: the first job's number.

    Returns:
        One :class:`SweepJob` per job, in order.
    """
    from rfl.learn.provenance import config_hash

    jobs = []
    for offset, overrides in enumerate(job_overrides):
        try:
            sweep_config = hydra_context.config_loader.load_sweep_config(config, list(overrides))
        except Exception as error:  # a job's override names no option or key: one line
            _raise_job_error(error, overrides)
        with open_dict(sweep_config.hydra.job):
            sweep_config.hydra.job.num = first_index + offset
        HydraConfig.instance().set_config(sweep_config)
        run_dir = Path(str(sweep_config.hydra.sweep.dir)) / str(sweep_config.hydra.sweep.subdir)
        task_cfg = sweep_config.copy()
        with open_dict(task_cfg):
            task_cfg.pop("hydra")
        _validate_job(task_cfg, overrides, sweep_config.hydra.runtime.choices)
        jobs.append(
            SweepJob(
                index=first_index + offset,
                overrides=list(overrides),
                run_dir=run_dir,
                config_hash=config_hash(task_cfg),
                sweep_config=sweep_config,
                seed=int(task_cfg.seed),
            )
        )
    HydraConfig.instance().set_config(config)
    _label_jobs(jobs)
    write_plan(Path(str(config.hydra.sweep.dir)), jobs)
    return jobs


PLAN = "sweep_plan.json"
"""Every run a sweep was launched for (all its launches), in its directory: ``rfl.collect``
finds a planned run that is absent (a missing last seed has no gap to show it)."""


def write_plan(sweep_dir: Path, jobs: list[SweepJob]) -> Path:
    """Add the jobs' run directories and seeds to ``sweep_dir/sweep_plan.json``."""
    import json

    from rfl.learn.provenance import atomic_write_text

    path = sweep_dir / PLAN
    try:
        planned = json.loads(path.read_text()).get("runs", {})
    except (OSError, ValueError, AttributeError):
        planned = {}
    for job in jobs:
        try:
            key = job.run_dir.relative_to(sweep_dir).as_posix()
        except ValueError:
            continue  # a run outside the sweep directory is not the sweep's to collect
        planned[key] = {"seed": job.seed, "overrides": list(job.overrides)}
    sweep_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps({"runs": planned}, indent=1, sort_keys=True) + "\n")
    return path


def _raise_job_error(error: Exception, overrides: list[str]) -> None:
    """Raise a config error of a sweep job as a :class:`ConfigError` naming the job."""
    from rfl.errors import ConfigError, as_config_error

    converted = as_config_error(error)
    if converted is None:
        raise error
    job = " ".join(filter_overrides(overrides))
    raise ConfigError(converted.key, f"{converted.reason} (sweep job: {job})") from None


def _validate_job(task_cfg: DictConfig, overrides: list[str], choices: object = None) -> None:
    """``rfl.config.validate`` for one job; the error names the key and the job."""
    from rfl.config import check_trainable, reject_schema_choices, validate
    from rfl.errors import ConfigError

    try:
        reject_schema_choices(choices)
        validate(task_cfg)
        if task_cfg.experiment.train:
            check_trainable(task_cfg)
    except ConfigError as error:
        _raise_job_error(error, overrides)


def _label_jobs(jobs: list[SweepJob]) -> None:
    """Label each job by the overrides whose values differ between the sweep's jobs."""
    shown = [filter_overrides(job.overrides) for job in jobs]
    values: dict[str, set[str]] = {}
    for overrides in shown:
        for item in overrides:
            key, _, value = item.partition("=")
            values.setdefault(key, set()).add(value)
    varying = {key for key, seen in values.items() if len(seen) > 1}
    for job, overrides in zip(jobs, shown, strict=True):
        own = [item for item in overrides if item.partition("=")[0] in varying]
        job.label = " ".join(own or overrides) or "(no overrides)"


ERROR_LINE = re.compile(r"^[\w.]*(Error|Exception|Failed|Interrupt)\b.*:")


def failure_line(log_text: str) -> str:
    """The most telling line of a failed job's log: its last exception line, else its last."""
    lines = [line.strip() for line in log_text.splitlines() if line.strip()]
    for line in reversed(lines):
        if ERROR_LINE.match(line) or line.startswith("error:"):
            return line
    lines = [line for line in lines if not line.startswith("Set the environment variable")]
    return lines[-1] if lines else ""


def format_duration(seconds: float) -> str:
    """``75`` -> ``1m15s``; ``3725`` -> ``1h02m``."""
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{(seconds % 3600) // 60:02d}m"


class SweepProgress:
    """Counts the sweep's jobs and prints a progress line with an ETA when one ends.

    The ETA is the mean wall time of the jobs that ran here, times the jobs still to end,
    over the number that run at once. Jobs that resumed from a checkpoint ran only their
    rest, so they count only while no job has run from the start. With ``from_rate`` (a
    scheduler's queue, where a job's time from submission includes its wait) it is the time
    so far per job ended, times the jobs still to end.
    """

    def __init__(
        self, total: int, parallel: int, stream: TextIO, *, from_rate: bool = False
    ) -> None:
        self.total, self.parallel, self.stream = total, max(1, parallel), stream
        self.from_rate = from_rate
        self.start = time.monotonic()
        self.finished = self.failed = self.skipped = 0
        self.durations: list[float] = []
        self.resumed: list[bool] = []
        self.failures: list[tuple[SweepJob, str]] = []

    @property
    def ended(self) -> int:
        return self.finished + self.failed + self.skipped

    def skip(self, job: SweepJob) -> None:
        self.skipped += 1
        print(
            f"[sweep] #{job.index} {job.label}: finished before (DONE); skipped", file=self.stream
        )

    def end(
        self, job: SweepJob, ok: bool, seconds: float, reason: str = "", resumed: bool = False
    ) -> None:
        """Record a job's end and print the progress line.

        Args:
            reason: why it failed.
            resumed: it started from a checkpoint (its time is not a whole run's).
        """
        self.durations.append(seconds)
        self.resumed.append(resumed)
        if ok:
            self.finished += 1
        else:
            self.failed += 1
            self.failures.append((job, reason))
            print(f"[sweep] #{job.index} {job.label}: FAILED: {reason}", file=self.stream)
        print(self.line(), file=self.stream, flush=True)

    def line(self) -> str:
        elapsed = time.monotonic() - self.start
        remaining = self.total - self.ended
        text = (
            f"[sweep] {self.ended}/{self.total} ended ({self.finished} finished, "
            f"{self.failed} failed, {self.skipped} skipped), elapsed {format_duration(elapsed)}"
        )
        if remaining and self.durations:
            if self.from_rate:
                eta = elapsed / len(self.durations) * remaining
            else:
                whole = [s for s, r in zip(self.durations, self.resumed, strict=True) if not r]
                samples = whole or self.durations
                mean = sum(samples) / len(samples)
                eta = mean * -(-remaining // self.parallel)
            text += f", ETA {format_duration(eta)}"
        return text

    def summary(self) -> str:
        """The sweep's outcome; every failed job with its overrides, run dir and reason."""
        lines = [self.line().replace("[sweep] ", "sweep: ", 1)]
        if self.failures:
            lines.append(f"FAILED jobs ({len(self.failures)}):")
            for job, reason in self.failures:
                lines.append(f"  #{job.index} {job.label}")
                lines.append(f"      run dir: {job.run_dir}")
                lines.append(f"      reason:  {reason}")
        else:
            lines.append("failed jobs: none")
        return "\n".join(lines)

    def write_summary(self, sweep_dir: Path) -> Path:
        """Print the summary and write it to ``sweep_dir/sweep_summary.txt``."""
        text = self.summary()
        print(text, file=self.stream, flush=True)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        from rfl.learn.provenance import atomic_write_text

        path = sweep_dir / SUMMARY
        atomic_write_text(path, text + "\n")
        return path


def skip_finished(
    jobs: list[SweepJob], progress: SweepProgress
) -> tuple[dict[int, JobStatus], list[SweepJob]]:
    """Mark the finished jobs skipped; returns their statuses and the jobs still to run."""
    status: dict[int, JobStatus] = {}
    todo = []
    for job in jobs:
        if job.is_finished():
            progress.skip(job)
            status[job.index] = JobStatus.COMPLETED
        else:
            todo.append(job)
    return status, todo


def job_returns(
    jobs: list[SweepJob], status: dict[int, JobStatus], progress: SweepProgress
) -> list[JobReturn]:
    """Hydra's results of the sweep, in job order; a failed job's value is the sweep's
    error, which Hydra's sweeper raises (and so exits 1) once all jobs have ended."""
    error = sweep_failed(progress) or SweepJobError("no failure")
    return [
        job.job_return(
            status[job.index], None if status[job.index] is JobStatus.COMPLETED else error
        )
        for job in jobs
    ]


def sweep_failed(progress: SweepProgress) -> SweepJobError | None:
    """The error a sweep with failed jobs ends with (Hydra then exits 1), or None."""
    if not progress.failures:
        return None
    names = "; ".join(f"#{job.index} {job.label}" for job, _ in progress.failures)
    return SweepJobError(f"{len(progress.failures)} of {progress.total} sweep jobs failed: {names}")


def select_int(config: DictConfig, key: str, default: int) -> int:
    """An integer from the sweep's config, or ``default`` where the key is absent."""
    value = OmegaConf.select(config, key)
    return default if value is None else int(value)
