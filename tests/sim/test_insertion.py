"""The controlled insertion in the simulator: nominal episodes, traces, determinism, faults.

Each module builds its environments once and steps many episodes in them (a build and reset
costs about 0.1 s after the first, which also compiles or loads the numba kernels).
"""

from __future__ import annotations

import types

import mujoco
import numpy as np
import pytest

from rfl.config import compose_config
from rfl.control.fsm import State
from rfl.sim import build_env, loop
from rfl.sim.panda import TORQUE_LIMITS_NM, TORQUE_RATE_LIMIT_NM_S

CONTROLLERS = ("impedance", "adaptive")
DT_S = 0.001
COL = {name: i for i, name in enumerate(loop.TRACE_COLUMNS)}
TAU_COLS = [COL[f"tau_cmd{i}"] for i in range(1, 8)]
INSTABILITY_WARNINGS = {
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
}


def make_env(*overrides: str):
    return build_env(compose_config(list(overrides)))


def run_episode(env, trace: bool = True, before_first_step=None):
    """One episode with zero residual actions; returns the last timestep."""
    ts = env.reset()
    if trace:
        env.task.start_trace(20000)  # after reset: initialize_episode rewinds the trace
    if before_first_step is not None:
        before_first_step(env)
    action = np.zeros(env.action_spec().shape)
    while not ts.last():
        ts = env.step(action)
    return ts


@pytest.fixture(scope="module")
def envs():
    """One nominal (no uncertainty) environment per controller, built lazily."""
    cache = {}

    def get(controller: str):
        if controller not in cache:
            cache[controller] = make_env("uncertainty=none", f"controller={controller}")
        return cache[controller]

    return get


@pytest.fixture(scope="module", params=CONTROLLERS)
def episode(request, envs):
    """A nominal episode per controller, with its trace."""
    env = envs(request.param)
    ts = run_episode(env)
    task = env.task
    return types.SimpleNamespace(
        controller=request.param,
        ts=ts,
        success=task.success,
        fault=task.fault,
        error=task.fsm.error,
        stats=task.stats.copy(),
        warnings=env.physics.data.warning.number.copy(),
        trace=task.trace(),
        state_steps=task.state_steps.copy(),
        tcp_to_goal_m=task.tcp_to_goal_m(env.physics),
    )


# ---- the nominal episode --------------------------------------------------------------------


def test_nominal_episode_succeeds(episode):
    assert episode.ts.last()
    assert episode.success is True
    assert episode.fault is None
    assert episode.error is None
    assert episode.ts.reward == 1.0
    assert episode.tcp_to_goal_m < 0.005


def test_nominal_episode_stats_are_within_limits(episode):
    s = episode.stats
    assert 0.0 <= s[loop.STAT_MAX_PENETRATION_M] <= 0.5e-3
    assert 0.0 < s[loop.STAT_MAX_ABS_TORQUE_NM] <= TORQUE_LIMITS_NM.max()
    assert 0.0 < s[loop.STAT_MAX_TORQUE_RATE_NM_S] <= TORQUE_RATE_LIMIT_NM_S + 1e-6
    assert s[loop.STAT_PHYSICS_STEPS] == len(episode.trace)
    assert episode.warnings.sum() == 0


def test_trace_torques_respect_the_limits_and_the_rate_limit(episode):
    tr = episode.trace
    assert tr.shape[1] == len(loop.TRACE_COLUMNS) == loop.N_TRACE
    assert len(tr) > 1000
    tau = tr[:, TAU_COLS]
    assert np.all(np.isfinite(tr))
    assert np.all(np.abs(tau) <= TORQUE_LIMITS_NM)
    # The robot's torque starts from zero at the episode start.
    rate = np.abs(np.diff(np.vstack([np.zeros(7), tau]), axis=0)) / DT_S
    assert rate.max() <= TORQUE_RATE_LIMIT_NM_S + 1e-6
    # The kernel's statistics agree with its trace.
    s = episode.stats
    assert s[loop.STAT_MAX_ABS_TORQUE_NM] == pytest.approx(np.abs(tau).max(), rel=1e-12)
    assert s[loop.STAT_MAX_TORQUE_RATE_NM_S] == pytest.approx(rate.max(), rel=1e-9)


def test_trace_time_and_states_progress_in_order(episode):
    tr = episode.trace
    t = tr[:, COL["t"]]
    np.testing.assert_allclose(np.diff(t), DT_S, atol=1e-9)
    assert t[0] == pytest.approx(0.0, abs=1e-12)
    states = tr[:, COL["state"]]
    assert np.all(np.diff(states) >= 0)
    expected = [
        State.MOVE_TO_PREINSERT,
        State.FIND_CONTACT,
        State.SEARCH_HOLE,
        State.FORCE_ALIGNMENT,
        State.INSERTION,
    ]
    np.testing.assert_array_equal(np.unique(states), [int(s) for s in expected])
    # The task's per-state step counts match the trace.
    steps = episode.state_steps
    for s in expected:
        assert steps[int(s)] == np.count_nonzero(states == int(s))
    # The tcp ends low in the bore, near its bottom.
    assert tr[-1, COL["tcp_z"]] < tr[0, COL["tcp_z"]] - 0.2


# ---- determinism ----------------------------------------------------------------------------


@pytest.mark.slow
def test_same_seed_gives_identical_traces_and_another_seed_differs():
    traces, poses = [], []
    for seed in (5, 5, 6):
        env = make_env("uncertainty=both", "seed=" + str(seed))
        run_episode(env)
        traces.append(env.task.trace())
        poses.append(np.concatenate([env.task.hole_pose.pos_m, env.task.hole_pose.quat]))
    assert traces[0].shape == traces[1].shape
    np.testing.assert_array_equal(traces[0], traces[1])
    np.testing.assert_array_equal(poses[0], poses[1])
    assert not np.array_equal(poses[0], poses[2])
    n = min(len(traces[0]), len(traces[2]))
    assert len(traces[0]) != len(traces[2]) or not np.array_equal(traces[0][:n], traces[2][:n])


# ---- physics faults -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("controller", "qvel"), [("impedance", 1e10), ("adaptive", np.nan)], ids=["huge", "nan"]
)
def test_physics_divergence_fails_the_episode_and_the_next_reset_recovers(envs, controller, qvel):
    """A diverged state trips MuJoCo's instability check (BADQVEL / BADQPOS): MuJoCo resets
    its data and counts a warning, which the kernel reports as a fault. (The kernel's own
    non-finite check cannot be reached this way: MuJoCo never leaves non-finite state.)"""
    env = envs(controller)

    def diverge(env):
        env.physics.data.qvel[:] = qvel

    ts = run_episode(env, before_first_step=diverge)
    task = env.task
    assert ts.last()
    assert ts.discount == 0.0 and ts.reward == 0.0
    assert task.fault == "mujoco warning"
    assert task.success is False
    assert env.physics.data.time < 0.025 + 1e-9  # ended in the first control period
    seen = set(np.flatnonzero(env.physics.data.warning.number))
    assert seen and seen <= {int(w) for w in INSTABILITY_WARNINGS}

    # The next episode is normal: counters cleared, controller state finite and reset.
    ts = env.reset()
    assert env.physics.data.warning.number.sum() == 0
    assert task.fault is None and task.success is False
    s = task.controller.state
    assert np.all(s.tau_prev == 0.0)
    assert np.all(np.isfinite(s.adapt.f_adapt)) and np.all(s.adapt.f_adapt == 0.0)
    ts = run_episode(env, trace=False)
    assert task.success is True and task.fault is None
    assert env.physics.data.warning.number.sum() == 0
    assert task.stats[loop.STAT_MAX_PENETRATION_M] <= 0.5e-3


def test_divergence_is_reported_even_with_a_warning_already_counted(envs):
    env = envs("impedance")

    def diverge(env):
        env.physics.data.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number = 1
        env.physics.data.qvel[:] = 1e10

    env.reset()
    diverge(env)
    ts = env.step(np.zeros(env.action_spec().shape))
    assert env.task.fault == "mujoco warning"
    assert ts.last()
