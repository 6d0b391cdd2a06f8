"""Exact cuts of the simulation's cost, each on against off in one run (``--only cuts``).

- ``prefix_cache_episode_speedup``: training episodes (``EpisodeRunner.run``, the default
  config, training-environment jobs at the curriculum's initial stds and at the evaluation
  stds) with the cached free-space prefix (:mod:`rfl.sim.prefix`) off over on, the same
  jobs interleaved on two runners in this process, after one warm-up episode each (the
  cached runner's records the prefix). ``prefix_cache_restored_share``: the share of those
  episodes that restored it.
"""

from __future__ import annotations

import time

from omegaconf import DictConfig


def bench_cuts(cfg: DictConfig) -> dict[str, float]:
    """The figures above, for the composed config ``cfg``."""
    from rfl.learn.rollout import EpisodeJob, EpisodeRunner

    cached, simulated = EpisodeRunner(cfg), EpisodeRunner(cfg)
    simulated.env.task.prefix_cache.off_reason = "off for the comparison"
    unc = cfg.uncertainty
    levels = [(float(level.pos), float(level.ori)) for level in (unc.initial, unc.eval)]
    warmup = EpisodeJob("train", 99, 0, *levels[0])
    for runner in (cached, simulated):
        runner.run(warmup)
    jobs = [EpisodeJob("train", env_id, 0, *levels[env_id % 2]) for env_id in range(16)]
    seconds = {"cached": 0.0, "simulated": 0.0}
    restored = cached.env.task.prefix_cache.restored
    for job in jobs:
        for name, runner in (("cached", cached), ("simulated", simulated)):
            t0 = time.perf_counter()
            runner.run(job)
            seconds[name] += time.perf_counter() - t0
    restored = cached.env.task.prefix_cache.restored - restored
    return {
        "prefix_cache_episode_speedup": seconds["simulated"] / seconds["cached"],
        "prefix_cache_restored_share": restored / len(jobs),
    }
