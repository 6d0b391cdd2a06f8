"""How two processes share the cores: the cores' own ceiling, a run's episode workers, and a
local sweep's layout.

- ``parallel_ceiling``: bare ``mujoco.mj_step`` throughput of 2 processes at once, each
  pinned to its own core, over that of 1 process alone. No Python, no pipes, nothing
  shared: the most any 2-worker speed-up (``parallel_speedup``) can be on these cores.
- :func:`pool_seconds`: episodes on a run's episode pool; ``parallel_speedup`` of
  ``python -m rfl.bench --only learn`` is its time on 1 worker over on 2.
- ``sweep_layout_speedup``: two short training runs (seeds 0 and 1 of one config, each a
  ``python -m rfl.run`` process as a local sweep starts it) run as 1 core per job (both at
  once, one episode worker each, each pinned to its core) against 2 cores per job (one
  after the other, two episode workers each). Above 1, one job per core finishes a sweep
  sooner: a job's PPO update leaves only its own core idle, and no round waits for the
  slower of two workers. Both layouts give the same results (``scale.workers`` is not part
  of a run's config hash, and ``tests/learn/test_run.py`` checks the metrics are equal).
  The times compared are each run's own ``wall_s`` from its zero-shot point to its end
  (``metrics.csv``): the steady state of a long run, without the process start and
  imports that a 30-minute run does not notice. ``sweep_job_s_1core`` and
  ``sweep_job_s_2cores`` are those seconds per run (the first halved: two runs share them);
  ``sweep_layout_speedup_with_startup`` compares whole processes instead.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig

from rfl.cores import available_cores

POOL_JOBS = 32
"""Evaluation episodes of :func:`pool_seconds` (more episodes, less idle tail)."""

CEILING_STEPS = 100_000
"""Physics steps each process times, per repeat."""

SWEEP_RUN_OVERRIDES = (
    "residual=hybrid",
    "uncertainty=both",
    "scale=quick",
    "scale.train_episodes=192",
    "scale.eval_interval=96",
    "scale.eval_episodes=8",
    "scale.zero_shot_episodes=8",
    "scale.final_eval_episodes=8",
    "scale.critic_warmup_episodes=16",
)
"""The short run of ``sweep_layout_speedup``: scale=quick's rounds (4 training environments,
16 episodes per PPO update, Kostrikov's 10 epochs), 192 training and 32 evaluation episodes."""


def pool_seconds(workers: int) -> float:
    """Seconds of :data:`POOL_JOBS` evaluation episodes on an episode pool of ``workers``.

    The default config at ``uncertainty=both`` with an untrained hybrid policy, holes drawn
    at 15 mm and 0.1 rad; after a warm-up of one episode per worker (imports, JIT caches).
    """
    from rfl.config import compose_config
    from rfl.learn.models import make_model
    from rfl.learn.rollout import EVAL, EpisodeJob, EpisodePool

    cfg = compose_config(["residual=hybrid", "uncertainty=both"])
    jobs = [EpisodeJob(EVAL, 1000 + i, 0, 0.015, 0.1) for i in range(POOL_JOBS)]
    weights = make_model(cfg, len(cfg.residual.scale)).state_dict()
    pool = EpisodePool(cfg, workers)
    try:
        pool.run(weights, jobs[:workers])
        t0 = time.perf_counter()
        pool.run(weights, jobs)
        return time.perf_counter() - t0
    finally:
        pool.close()


def _steps_per_s(core: int, barrier, results) -> None:
    """Pinned to ``core``: best of 3 timings of CEILING_STEPS bare physics steps."""
    import mujoco

    from rfl.config import compose_config
    from rfl.sim import build_env

    os.sched_setaffinity(0, {core})
    env = build_env(compose_config([]), pos_std_m=0.0, ori_std_rad=0.0, raw_torque=True)
    model, data = env.physics.model.ptr, env.physics.data.ptr
    if barrier is not None:
        barrier.wait()
    best = math.inf
    for _ in range(3):
        env.reset()
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, CEILING_STEPS)
        best = min(best, time.perf_counter() - t0)
    results.put(CEILING_STEPS / best)


def parallel_ceiling(cores: tuple[int, int]) -> float:
    """Physics throughput of two pinned processes at once over one alone."""
    context = mp.get_context("spawn")
    results = context.Queue()
    alone = context.Process(target=_steps_per_s, args=(cores[0], None, results))
    alone.start()
    alone.join()
    single = results.get()
    barrier = context.Barrier(2)
    pair = [context.Process(target=_steps_per_s, args=(c, barrier, results)) for c in cores]
    for proc in pair:
        proc.start()
    for proc in pair:
        proc.join()
    return (results.get() + results.get()) / single


def _start_run(seed: int, workers: int, cores: set[int], run_dir: Path) -> subprocess.Popen:
    command = [
        sys.executable,
        "-m",
        "rfl.run",
        *SWEEP_RUN_OVERRIDES,
        f"seed={seed}",
        f"scale.workers={workers}",
        f"hydra.run.dir={run_dir}",
    ]
    return subprocess.Popen(
        command,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=lambda: os.sched_setaffinity(0, cores),
    )


def _wait(processes: list[subprocess.Popen]) -> None:
    for proc in processes:
        if proc.wait() != 0:
            raise RuntimeError(f"benchmark run failed (exit {proc.returncode}): {proc.args}")


def _steady_s(run_dir: Path) -> float:
    """A run's wall seconds from its zero-shot point to its end (``metrics.csv``)."""
    wall = pd.read_csv(run_dir / "metrics.csv")["wall_s"]
    return float(wall.iloc[-1] - wall.iloc[0])


def sweep_layout(cores: tuple[int, int], root: Path) -> dict[str, float]:
    """Seconds per run of each layout, steady state and whole processes (module doc)."""
    one, two = root / "one_core", root / "two_cores"
    t0 = time.perf_counter()
    _wait([_start_run(seed, 1, {cores[seed]}, one / f"s{seed}") for seed in (0, 1)])
    one_process_s = (time.perf_counter() - t0) / 2
    t0 = time.perf_counter()
    for seed in (0, 1):
        _wait([_start_run(seed, 2, set(cores), two / f"s{seed}")])
    two_process_s = (time.perf_counter() - t0) / 2
    # Both 1-core runs ran at once: their mean steady time yields two runs.
    one_core = sum(_steady_s(one / f"s{seed}") for seed in (0, 1)) / 2 / 2
    two_cores = sum(_steady_s(two / f"s{seed}") for seed in (0, 1)) / 2
    return {
        "sweep_layout_speedup": two_cores / one_core,
        "sweep_layout_speedup_with_startup": two_process_s / one_process_s,
        "sweep_job_s_1core": one_core,
        "sweep_job_s_2cores": two_cores,
    }


def parallel(cfg: DictConfig) -> dict[str, float]:
    """The figures of the module docstring (NaN on fewer than 2 cores)."""
    del cfg  # fixed configurations: the figures compare layouts, not settings
    cores = available_cores()
    if len(cores) < 2:
        nan = math.nan
        return {
            "parallel_ceiling": nan,
            "sweep_layout_speedup": nan,
            "sweep_layout_speedup_with_startup": nan,
            "sweep_job_s_1core": nan,
            "sweep_job_s_2cores": nan,
        }
    pair = (cores[0], cores[1])
    with tempfile.TemporaryDirectory() as tmp:
        layout = sweep_layout(pair, Path(tmp))
    return {"parallel_ceiling": parallel_ceiling(pair), **layout}
