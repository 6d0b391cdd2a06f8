"""The reference of every ``*_episode_ratio``: the ``mujoco.rollout`` replay of an episode's
physics, in C with no Python per step; and the short training run those ratios time."""

from __future__ import annotations

import contextlib
import copy
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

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


def full_physics_state(env) -> np.ndarray:
    """``env``'s full-physics state (``mjSTATE_FULLPHYSICS``: time, qpos, qvel, ...), what
    ``mujoco.rollout`` starts from."""
    model, data = env.physics.model.ptr, env.physics.data.ptr
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, out, spec)
    return out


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
    timestep = env.reset()
    initial = full_physics_state(env)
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


@dataclass(frozen=True)
class RunReplay:
    """The ``mujoco.rollout`` replay of every episode of a training run.

    Attributes:
        seconds: replay wall seconds, all episodes.
        steps: physics steps replayed (every step of every episode, a restored prefix's
            included).
        episodes: episodes replayed (training and evaluation).
        max_qpos_deviation: largest |qpos| difference between an episode's last state and
            its replay's, rad (0: the replay is the episode's physics, bit for bit).
    """

    seconds: float
    steps: int
    episodes: int
    max_qpos_deviation: float


@dataclass
class _Recorded:
    """One recorded episode: its model (the hole pose is in ``body_pos``), first and last
    full-physics states and torques (T, 7) in N m."""

    model: mujoco.MjModel
    initial: np.ndarray
    final: np.ndarray
    control: np.ndarray


@contextlib.contextmanager
def _recording_episodes() -> Iterator[list[_Recorded]]:
    """Within the block, every :func:`rfl.sim.episode.run_episode` goes the traced way (the
    same episode bit for bit, ``tests/sim/test_prefix.py``) and is appended to the yielded
    list (:class:`_Recorded`)."""
    import rfl.sim.episode as episode_module
    from rfl.sim import loop

    original = episode_module.run_episode
    first = loop.TRACE_COLUMNS.index("tau_cmd1")
    recorded: list[_Recorded] = []

    def recording(env, episode, seed, policy=None, trace=False, on_control_step=None):
        start: dict[str, object] = {}

        def hook() -> None:
            if not start:  # right after the reset, before the first physics step
                start["model"] = copy.copy(env.physics.model.ptr)
                start["initial"] = full_physics_state(env)
            if on_control_step is not None:
                on_control_step()

        result = original(env, episode, seed, policy, trace=True, on_control_step=hook)
        torques = np.ascontiguousarray(result.trace[:, first : first + 7])
        final = full_physics_state(env)
        recorded.append(_Recorded(start["model"], start["initial"], final, torques))
        if not trace:
            result.trace = None
        return result

    episode_module.run_episode = recording
    try:
        yield recorded
    finally:
        episode_module.run_episode = original


def record_training_run(cfg: DictConfig) -> list[_Recorded]:
    """Make ``cfg``'s training run (in one process) with every episode recorded. The same
    seed makes the same episodes, so these are the episodes of any run of ``cfg``."""
    from rfl.learn.trainer import Trainer

    with _recording_episodes() as recorded, tempfile.TemporaryDirectory() as tmp:
        Trainer(cfg, Path(tmp), progress=False).train()
    return recorded


def replay_recorded(recorded: list[_Recorded]) -> RunReplay:
    """Replay each recorded episode with ``mujoco.rollout``; only the rollouts are timed."""
    seconds, steps, deviation = 0.0, 0, 0.0
    for episode in recorded:
        model = episode.model
        data = mujoco.MjData(model)
        t0 = time.perf_counter()
        states, _ = rollout.rollout(model, data, episode.initial[None], episode.control[None])
        seconds += time.perf_counter() - t0
        steps += len(episode.control)
        qpos = slice(1, 1 + model.nq)  # full-physics state: time, then qpos
        gap = np.abs(states[0, -1, qpos] - episode.final[qpos]).max()
        deviation = max(deviation, float(gap))
    return RunReplay(seconds, steps, len(recorded), deviation)
