"""The episode loop: run one episode of the controlled insertion and summarise it.

:func:`run_episode` is the one loop of rfl: training
(:meth:`rfl.learn.rollout.EpisodeRunner.run`, with its recording policy),
``python -m rfl.evaluate`` and ``policy=checkpoint`` (:class:`rfl.policies.CheckpointPolicy`)
all call it. A *policy step* is one control step (25 ms) in a state where the policy acts,
followed by the control steps of the controller alone up to the policy's next state
(:meth:`~rfl.sim.insertion.InsertionEnvironment.step_to_policy`); the policy is asked once
per policy step, and only there.

Two ways through the same episode, bit for bit the same:

- without per-control-step hooks: ``reset_to_policy`` / ``step_to_policy``, which restore the
  cached free-space prefix where that gives the same episode (:mod:`rfl.sim.prefix`);
- with a trace or an ``on_control_step`` hook (video frames): ``reset`` and ``step``, every
  control step simulated and seen.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from dm_control import composer

from rfl.control.fsm import ACTIVE_STATES
from rfl.sim import loop

EPISODE_COLUMNS = (
    ["episode", "seed", "success", "physics_steps", "final_state"]
    + [f"steps_{s.label}" for s in ACTIVE_STATES]
    + ["hole_dx", "hole_dy", "hole_rx", "hole_ry"]
    + ["max_penetration_mm", "max_abs_torque", "max_torque_rate", "physics_warnings"]
    + ["fsm_error", "fault", "wall_s"]
)
"""Columns of ``episodes.csv``: hole offsets in m, tilts in rad, torques in Nm (rate Nm/s)."""

Policy = Callable[[object], np.ndarray]
"""Maps a ``dm_env.TimeStep`` to the next action; asked once per policy step. If it has a
``reset(env)`` method, that is called at the start of every episode, after the reset."""


@dataclass
class EpisodeResult:
    """One finished episode.

    Attributes:
        row: its summary (:data:`EPISODE_COLUMNS`).
        trace: one row per physics step (``loop.TRACE_COLUMNS``) if recorded, else None.
        rewards: (policy steps,) the reward of each policy step, summed over its control
            steps (0 or 1: the episode ends at the first success).
        terminated: the task ended it (success, the state machine finished, a physics or
            action fault); otherwise the time limit truncated it.
    """

    row: dict[str, object]
    trace: np.ndarray | None = None
    rewards: np.ndarray = field(default_factory=lambda: np.zeros(0))
    terminated: bool = False

    @property
    def policy_steps(self) -> int:
        """How many times the policy was asked."""
        return len(self.rewards)


def run_episode(
    env: composer.Environment,
    episode: int,
    seed: int,
    policy: Policy | None = None,
    trace: bool = False,
    on_control_step: Callable[[], None] | None = None,
) -> EpisodeResult:
    """Reset ``env`` and run it to the end of the episode.

    Args:
        env: an environment from :func:`rfl.sim.build_env` (controlled insertion).
        episode: the episode's index, for the summary row.
        seed: the run's seed, for the summary row.
        policy: the residual policy, asked once per policy step (see the module
            docstring); ``None`` sends zero actions.
        trace: record one trace row per physics step (columns ``loop.TRACE_COLUMNS``).
        on_control_step: called after the reset and after every control step (e.g. to
            grab a video frame).
    """
    start = time.perf_counter()
    task = env.task
    if trace or on_control_step is not None:
        timestep = env.reset()
        if trace:
            task.start_trace()
        _reset(policy, env)
        if on_control_step:
            on_control_step()
        timestep = _to_policy(env, timestep, 0.0, on_control_step)

        def step_to_policy(action):
            timestep = env.step(action)
            if on_control_step:
                on_control_step()
            return _to_policy(env, timestep, timestep.reward or 0.0, on_control_step)
    else:
        timestep, _ = env.reset_to_policy()
        _reset(policy, env)

        def step_to_policy(action):
            return env.step_to_policy(action)[0]

    zero = np.zeros(env.action_spec().shape)
    rewards = []
    while not timestep.last():
        timestep = step_to_policy(policy(timestep) if policy is not None else zero)
        rewards.append(float(timestep.reward or 0.0))
    return EpisodeResult(
        row=_summary(env, episode, seed, time.perf_counter() - start),
        trace=task.trace() if trace else None,
        rewards=np.asarray(rewards, np.float64),
        terminated=bool(task.should_terminate_episode(env.physics)),
    )


def _reset(policy: Policy | None, env) -> None:
    if policy is not None and hasattr(policy, "reset"):
        policy.reset(env)


def _to_policy(env, timestep, reward: float, on_control_step: Callable[[], None] | None):
    """Zero actions through the states where the policy does not act, calling the hook after
    each control step; ``timestep`` with the rewards summed (as ``step_to_policy``)."""
    zero = np.zeros(env.action_spec().shape)
    while not timestep.last() and not env.task.policy_active:
        timestep = env.step(zero)
        reward += timestep.reward or 0.0
        if on_control_step:
            on_control_step()
    return timestep._replace(reward=reward)


def _summary(env, episode: int, seed: int, wall_s: float) -> dict[str, object]:
    """The episode's row of ``episodes.csv``."""
    task = env.task
    pose = task.hole_pose
    row: dict[str, object] = {
        "episode": episode,
        "seed": seed,
        "success": int(task.success),
        "physics_steps": int(task.stats[loop.STAT_PHYSICS_STEPS]),
        "final_state": task.fsm.state.label,
    }
    for state in ACTIVE_STATES:
        row[f"steps_{state.label}"] = int(task.state_steps[state])
    row.update(
        hole_dx=float(pose.offset_m[0]),
        hole_dy=float(pose.offset_m[1]),
        hole_rx=float(pose.tilt_rad[0]),
        hole_ry=float(pose.tilt_rad[1]),
        max_penetration_mm=float(task.stats[loop.STAT_MAX_PENETRATION_M] * 1e3),
        max_abs_torque=float(task.stats[loop.STAT_MAX_ABS_TORQUE_NM]),
        max_torque_rate=float(task.stats[loop.STAT_MAX_TORQUE_RATE_NM_S]),
        physics_warnings=int(env.physics.data.warning.number.sum()),
        fsm_error=task.fsm.error or "",
        fault=task.fault or "",
        wall_s=wall_s,
    )
    return row
