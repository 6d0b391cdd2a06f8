"""Episode lengths in policy steps and physics steps (paper §III-B: ~150 and ~6000).

Runs N episodes of ``residual=hybrid`` (zero policy: the plain controller) through
``step_to_policy``, the policy's view of the environment, and prints the mean number of
policy steps (40 Hz steps in which the policy acts) and physics steps (1 ms) per episode.

Usage: ``python experiments/episode_lengths.py [uncertainty] [episodes]``.
"""

from __future__ import annotations

import sys

import numpy as np

import rfl  # noqa: F401
from rfl.config import compose_config
from rfl.sim import build_env
from rfl.sim.loop import STAT_PHYSICS_STEPS


def main() -> None:
    uncertainty = sys.argv[1] if len(sys.argv) > 1 else "both"
    episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    env = build_env(compose_config(["residual=hybrid", f"uncertainty={uncertainty}"]))
    zero = np.zeros(env.action_spec().shape)
    policy_steps, physics_steps, successes = [], [], []
    for _ in range(episodes):
        timestep, _ = env.reset_to_policy()
        n = 0
        while not timestep.last():
            timestep, _ = env.step_to_policy(zero)
            n += 1
        policy_steps.append(n)
        physics_steps.append(env.task.stats[STAT_PHYSICS_STEPS])
        successes.append(env.task.success)
    print(
        f"uncertainty={uncertainty} ({episodes} episodes, success {np.mean(successes):.2f}): "
        f"{np.mean(policy_steps):.0f} policy steps (min {min(policy_steps)}, max "
        f"{max(policy_steps)}), {np.mean(physics_steps):.0f} physics steps per episode"
    )


if __name__ == "__main__":
    main()
