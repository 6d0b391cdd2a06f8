"""The kernel's call path: the compiled entry point gives the dispatcher's episodes."""

from __future__ import annotations

import numba
import numpy as np

from rfl.config import compose_config
from rfl.sim import build_env, loop


@numba.njit
def _scaled_sum(values, scale):
    return (values * scale).sum()


def test_entry_point_is_the_compiled_overload_and_falls_back_to_the_dispatcher():
    args = (np.arange(4.0), 2.0)
    expected = _scaled_sum(*args)
    entry = loop.entry_point(_scaled_sum, args)
    assert entry is not _scaled_sum and entry(*args) == expected
    assert loop.entry_point(_scaled_sum, (np.arange(4), 2)) is _scaled_sum  # not compiled
    wrapper = lambda *a: _scaled_sum(*a)  # noqa: E731
    assert loop.entry_point(wrapper, args) is wrapper


def _episode(env, seed: int) -> tuple:
    env.random_state.seed(seed)
    env.task.set_uncertainty(0.015, 0.1)
    env.task.start_trace()
    timestep = env.reset()
    rng = np.random.default_rng(seed)
    distances = []
    while not timestep.last():
        timestep = env.step(rng.uniform(-0.5, 0.5, 14) if env.task.policy_active else np.zeros(14))
        physics = env.physics
        tcp = physics.bind(env.task.peg.tcp_site).xpos
        goal = physics.bind(env.task.hole.goal_site).xpos
        distances.append((float(np.linalg.norm(tcp - goal)), env.task.tcp_to_goal_m(physics)))
    return env.task.trace(), env.task.stats.copy(), np.array(distances)


def test_episodes_through_the_entry_point_equal_those_through_the_dispatcher():
    cfg = compose_config(["residual=hybrid"])
    direct, dispatched = build_env(cfg), build_env(cfg)
    for seed in range(2):
        dispatched.task._kernel = loop.run_period  # every call through numba's dispatcher
        trace_a, stats_a, distances = _episode(direct, seed)
        trace_b, stats_b, _ = _episode(dispatched, seed)
        np.testing.assert_array_equal(trace_a, trace_b)
        np.testing.assert_array_equal(stats_a, stats_b)
        # The site views' distance is np.linalg.norm's of the bound sites, bit for bit.
        np.testing.assert_array_equal(distances[:, 0], distances[:, 1])
    assert direct.task._kernel is not loop.run_period
