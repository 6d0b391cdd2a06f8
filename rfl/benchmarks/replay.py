"""The reference of every ``*_episode_ratio``: the ``mujoco.rollout`` replay of an episode's
physics, in C with no Python per step; and the short training run those ratios time."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import rollout
from omegaconf import DictConfig

SHORT_RUN_OVERRIDES = (
    "scale=smoke",
    "scale.workers=0",
    "scale.train_episodes=16",
    "scale.eval_interval=8",
    "scale.eval_episodes=4",
    "scale.zero_shot_episodes=4",
    "scale.n_train_envs=4",
)
"""The short training run of every ``*_train_episode_ratio``: one process, 16 training and
16 evaluation episodes (4 zero-shot, 4 at episode 8, 4 at 16, 4 final)."""


def record_episode(env, action_value: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
    """Step one episode of ``env`` from reset; return what replays its physics.

    Returns (initial full-physics state, commanded torques (T, 7) in N m, one per physics
    step, seconds of stepping). The episode runs through ``env.step`` (state machine,
    composer and the 1 kHz kernel); in the policy's states the action is the constant
    ``action_value`` in every dimension, elsewhere zero.
    """
    from rfl.sim import loop

    zero = np.zeros(env.action_spec().shape)
    action = np.full(env.action_spec().shape, action_value)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    timestep = env.reset()
    model, data = env.physics.model.ptr, env.physics.data.ptr
    initial = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, initial, spec)
    env.task.start_trace()
    t0 = time.perf_counter()
    while not timestep.last():
        timestep = env.step(action if env.task.policy_active else zero)
    episode_s = time.perf_counter() - t0
    first = loop.TRACE_COLUMNS.index("tau_cmd1")
    control = np.ascontiguousarray(env.task.trace()[:, first : first + 7])
    return initial, control, episode_s


def replay_s(model: mujoco.MjModel, initial: np.ndarray, control: np.ndarray) -> float:
    """Seconds of one ``mujoco.rollout`` of ``control`` (T, 7) from the state ``initial``."""
    replay_data = mujoco.MjData(model)
    t0 = time.perf_counter()
    rollout.rollout(model, replay_data, initial[None], control[None])
    return time.perf_counter() - t0


def replay_s_per_step(cfg: DictConfig, episodes: int = 4) -> float:
    """Seconds per physics step of replaying ``episodes`` controller-only episodes of ``cfg``.

    Each episode is stepped once by :func:`record_episode` with zero actions, then its
    physics steps are replayed from the same initial state with those torques; only the
    replays are timed.
    """
    from rfl.sim import build_env

    env = build_env(cfg)
    total_s, total_steps = 0.0, 0
    for _ in range(episodes):
        initial, control, _ = record_episode(env)
        total_s += replay_s(env.physics.model.ptr, initial, control)
        total_steps += len(control)
    return total_s / total_steps
