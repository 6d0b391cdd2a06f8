"""Run one episode of the controlled insertion and summarise it (one row of episodes.csv)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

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
"""Maps a ``dm_env.TimeStep`` to the next action."""


@dataclass
class EpisodeResult:
    """One finished episode: its summary row and, if recorded, its per-step trace."""

    row: dict[str, object]
    trace: np.ndarray | None = None
    frames: list[np.ndarray] | None = None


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
        policy: the residual policy, queried only in the states where it acts; ``None``
            sends zero actions.
        trace: record one trace row per physics step (columns ``loop.TRACE_COLUMNS``).
        on_control_step: called after the reset and after every control step (e.g. to
            grab a video frame). Without it, the controller-only steps before the policy's
            first state go through ``advance_to_policy`` (the cached prefix of
            :mod:`rfl.sim.prefix` where that gives the same episode bit for bit).
    """
    start = time.perf_counter()
    timestep = env.reset()
    task = env.task
    if trace:
        task.start_trace()
    zero = np.zeros(env.action_spec().shape)
    if policy is not None and hasattr(policy, "reset"):
        policy.reset(env)
    if on_control_step:
        on_control_step()
    elif hasattr(env, "advance_to_policy"):
        timestep, _ = env.advance_to_policy(timestep)
    while not timestep.last():
        action = policy(timestep) if policy is not None and task.policy_active else zero
        timestep = env.step(action)
        if on_control_step:
            on_control_step()
    physics = env.physics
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
        physics_warnings=int(physics.data.warning.number.sum()),
        fsm_error=task.fsm.error or "",
        fault=task.fault or "",
        wall_s=time.perf_counter() - start,
    )
    return EpisodeResult(row=row, trace=task.trace() if trace else None)
