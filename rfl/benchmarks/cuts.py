"""Exact cuts of the simulation's cost, each on against off in one run (``--only cuts``).

- ``prefix_cache_episode_speedup``: training episodes (``EpisodeRunner.run``, the default
  config, training-environment jobs at the curriculum's initial stds and at the evaluation
  stds) with the cached free-space prefix (:mod:`rfl.sim.prefix`) off over on, the same
  jobs interleaved on two runners in this process, after one warm-up episode each (the
  cached runner's records the prefix). Timed in CPU seconds of this process
  (``time.process_time``; the episodes are single-threaded), which other processes on a
  shared machine disturb less than wall time. ``prefix_cache_restored_share``: the share of
  those episodes that restored it; ``prefix_cache_restored_steps``: the physics steps a
  restored episode did not simulate, on average.
- ``control_step_cuts_episode_speedup``: the same jobs on a third runner whose task calls
  the kernel through numba's dispatcher (type resolution at every call, as before
  :func:`rfl.sim.loop.entry_point`) and computes the tcp-goal distance with two
  ``physics.bind`` (as before the site views), over the default runner; both restore the
  prefix. ``reward_us_bind`` / ``reward_us_views``: that distance per call, both ways.
- ``sector_cull_episode_speedup``: the same jobs on a fourth runner without the cull of the
  peg-sector pairs that cannot touch (:mod:`rfl.sim.sector_cull`), over the default runner;
  both restore the prefix.
"""

from __future__ import annotations

import time
import types

import numpy as np
from omegaconf import DictConfig


def _interleaved(runners: dict, jobs: list) -> dict[str, float]:
    """CPU seconds of each runner over ``jobs``, run in turn job by job."""
    seconds = dict.fromkeys(runners, 0.0)
    for job in jobs:
        for name, runner in runners.items():
            t0 = time.process_time()
            runner.run(job)
            seconds[name] += time.process_time() - t0
    return seconds


def _bind_distance(task, physics) -> float:
    """The tcp-goal distance as before the site views: two ``physics.bind`` per call."""
    tcp = physics.bind(task.peg.tcp_site).xpos
    goal = physics.bind(task.hole.goal_site).xpos
    return float(np.linalg.norm(tcp - goal))


def _per_call_us(fn, n: int = 2000) -> float:
    fn()
    t0 = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t0) / n * 1e6


def bench_cuts(cfg: DictConfig) -> dict[str, float]:
    """The figures above, for the composed config ``cfg``."""
    from rfl.learn.rollout import EpisodeJob, EpisodeRunner
    from rfl.sim import loop

    cached, simulated, plain, unculled = (EpisodeRunner(cfg) for _ in range(4))
    simulated.env.task.prefix_cache.off_reason = "off for the comparison"
    unculled.env.task.switch_off_sector_cull("off for the comparison")
    unc = cfg.uncertainty
    levels = [(float(level.pos), float(level.ori)) for level in (unc.initial, unc.eval)]
    warmup = EpisodeJob("train", 99, 0, *levels[0])
    for runner in (cached, simulated, plain, unculled):
        runner.run(warmup)
    # The per-control-step path as before its cuts: the dispatcher, physics.bind.
    task = plain.env.task
    task._kernel = loop.run_period
    task.tcp_to_goal_m = types.MethodType(_bind_distance, task)
    jobs = [EpisodeJob("train", env_id, 0, *levels[env_id % 2]) for env_id in range(16)]
    cache = cached.env.task.prefix_cache
    restored, steps = cache.restored, cache.restored_steps
    runners = {"cached": cached, "simulated": simulated, "plain": plain, "unculled": unculled}
    seconds = _interleaved(runners, jobs)
    restored, steps = cache.restored - restored, cache.restored_steps - steps
    task, physics = cached.env.task, cached.env.physics
    return {
        "prefix_cache_episode_speedup": seconds["simulated"] / seconds["cached"],
        "prefix_cache_restored_share": restored / len(jobs),
        "prefix_cache_restored_steps": steps / max(restored, 1),
        "control_step_cuts_episode_speedup": seconds["plain"] / seconds["cached"],
        "sector_cull_episode_speedup": seconds["unculled"] / seconds["cached"],
        "reward_us_bind": _per_call_us(lambda: _bind_distance(task, physics)),
        "reward_us_views": _per_call_us(lambda: task.tcp_to_goal_m(physics)),
    }
