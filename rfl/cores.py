"""CPU cores: how many a run may use, and how a local sweep shares them among its jobs.

``scale.workers: null`` (the default of ``scale=quick`` and ``scale=paper``) means one episode
worker process per core this process may run on (``os.sched_getaffinity``: what Slurm's
``--cpus-per-task``, ``taskset`` or the local sweep launcher gave it), not the machine's
core count.
"""

from __future__ import annotations

import os

TORCH_THREADS = 1
"""Torch intra-op threads of a run's learner and of each episode worker: a run's parallelism
is its worker processes, one per core, which more threads per process would oversubscribe."""

CORES_PER_SWEEP_JOB = 1
"""Cores a local sweep gives each job when neither ``hydra.launcher.n_jobs`` nor
``scale.workers`` says: one job per core, each with one episode worker, finishes a sweep
sooner than half as many jobs with two workers each (a job's PPO update then idles only its
own core, and no round waits for the slower of two workers): ``sweep_layout_speedup`` of
``python -m rfl.bench --only parallel``. A run's results do not depend on its workers."""


def available_cores() -> tuple[int, ...]:
    """The ids of the cores this process may run on (sorted)."""
    try:
        return tuple(sorted(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity API (not Linux)
        return tuple(range(os.cpu_count() or 1))


def episode_workers(configured: int | None) -> int:
    """Episode worker processes of a run: ``scale.workers``, or one per available core."""
    return len(available_cores()) if configured is None else int(configured)


def split_cores(cores: tuple[int, ...], parts: int) -> list[tuple[int, ...]]:
    """``cores`` in ``parts`` contiguous groups as even as can be (each non-empty; parts
    beyond ``len(cores)`` share the cores round-robin)."""
    if parts < 1:
        raise ValueError(f"parts must be >= 1, got {parts}")
    if parts > len(cores):
        return [(cores[i % len(cores)],) for i in range(parts)]
    size, extra = divmod(len(cores), parts)
    groups, start = [], 0
    for i in range(parts):
        end = start + size + (1 if i < extra else 0)
        groups.append(cores[start:end])
        start = end
    return groups
