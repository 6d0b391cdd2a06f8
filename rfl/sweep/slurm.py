"""Slurm (and submitit-local) launchers: ``hydra/launcher=rfl_submitit_slurm|rfl_submitit_local``.

They are hydra-submitit-launcher's launchers with three changes:

- **A failed job is a failed job.** Hydra's ``run_job`` catches the task's exception and
  returns it, so the submitit process ends normally and Slurm records COMPLETED. Here the
  job re-raises it: the process exits non-zero, Slurm records FAILED, ``sacct`` shows it.
- **A sweep waits for all its jobs.** The stock launcher raises at the first failed job's
  result, before the others are read; here every job is waited for, a progress line with an
  ETA is printed as each ends, and the failure summary (``sweep_summary.txt``) names every
  failed job with its Slurm job id and log.
- **Bookkeeping.** Jobs whose run holds ``DONE`` with the same config hash are not
  submitted. On a timeout or preemption submitit calls ``checkpoint``, which requeues the
  same job (``max_num_timeout`` times); it resumes from the run's last checkpoint, since its
  run directory is derived from its overrides.
"""

from __future__ import annotations

import sys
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

from rfl.sweep.jobs import SweepProgress, failure_line, job_returns, plan_jobs, skip_finished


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
        result: JobReturn = super().__call__(*args, **kwargs)  # type: ignore[misc]
        if result.status is JobStatus.FAILED:
            raise result._return_value
        return result

    def launch(
        self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int
    ) -> Sequence[JobReturn]:
        from submitit.core.utils import FailedJobError, UncompletedJobError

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
                for index, handle in list(waiting.items()):
                    if not handle.done():
                        continue
                    del waiting[index]
                    job = by_index[index]
                    try:
                        handle.results()
                        ok, reason = job.is_finished(), "no DONE marker"
                    except (FailedJobError, UncompletedJobError) as error:
                        ok, reason = False, failure_line(str(error)) or type(error).__name__
                    if not ok:
                        reason = (
                            f"{reason}; job {handle.job_id} ({handle.state}); "
                            f"log {handle.paths.stderr}"
                        )
                    progress.end(job, ok, time.monotonic() - start, reason)
                    status[index] = JobStatus.COMPLETED if ok else JobStatus.FAILED
                if waiting:
                    time.sleep(self.poll_s)
        progress.write_summary(sweep_dir)
        return job_returns(jobs, status, progress)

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
    """Slurm: see the module doc."""


class RflSubmititLocalLauncher(FailingJobsMixin, LocalLauncher):
    """submitit's local executor (processes on this machine): see the module doc."""
