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


def replay_s_per_step(cfg: DictConfig, episodes: int = 4) -> float:
    """Seconds per physics step of replaying ``episodes`` controller-only episodes of ``cfg``.

    Each episode is stepped once through ``env.step`` with zero actions (recording the
    commanded torques), then its physics steps are replayed from the same initial state
    with those torques by ``mujoco.rollout``; only the replays are timed.
    """
    from rfl.sim import build_env, loop

    env = build_env(cfg)
    zero = np.zeros(env.action_spec().shape)
    first = loop.TRACE_COLUMNS.index("tau_cmd1")
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    replay_s, replay_steps = 0.0, 0
    for _ in range(episodes):
        env.reset()
        model, data = env.physics.model.ptr, env.physics.data.ptr
        initial = np.empty(mujoco.mj_stateSize(model, spec))
        mujoco.mj_getState(model, data, initial, spec)
        env.task.start_trace()
        while not env.step(zero).last():
            pass
        control = np.ascontiguousarray(env.task.trace()[:, first : first + 7])
        t0 = time.perf_counter()
        rollout.rollout(model, mujoco.MjData(model), initial[None], control[None])
        replay_s += time.perf_counter() - t0
        replay_steps += len(control)
    return replay_s / replay_steps
