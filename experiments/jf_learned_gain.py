"""What a trained joint-feedback policy does in the search: its effective search gain.

``experiments/jf_search_headroom.py`` shows that a residual ``dq = -k J^+ d`` during
``search_hole`` (``d``: tcp position minus the first-contact position, in the base frame)
magnifies the controller's spiral ``1 / (1 - k)`` times and gains up to 0.3 under position
uncertainty. This script asks whether PPO found that residual: it runs each trained run's
mean policy (``policy=checkpoint``) on the same evaluation holes as the headroom script
(``uncertainty=position``'s eval std, seed 0's hole sequence) and, at every 25 ms policy
step in ``search_hole``, the tcp displacement the residual commands,

    dx = J(q) (clip(a, -1, 1) * residual.scale)     (m, base frame, first-order),

against ``d``. The least-squares fit ``dx = -k d`` over all search steps is the effective
gain ``k`` (0: no magnification; the headroom's best gains are 0.7-0.8); ``k_x`` and ``k_y``
are the diagonal of the 2x2 fit.

Usage::

    python experiments/jf_learned_gain.py RUN_DIR [RUN_DIR ...] --episodes 60
    # -> results/learning_ablation/jf_learned_gain.csv (one row per run)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.config import compose_config
from rfl.control.fsm import State
from rfl.policies import CheckpointPolicy
from rfl.sim import build_env
from rfl.sim.episode import run_episode

OUT = Path("results/learning_ablation/jf_learned_gain.csv")


class RecordingPolicy:
    """A checkpoint policy that records ``(d_x, d_y, dx_x, dx_y)`` (m) at each search step."""

    def __init__(self, policy: CheckpointPolicy, env, scale: np.ndarray) -> None:
        self.policy, self.env, self.scale = policy, env, scale
        self.records: list[tuple[float, float, float, float]] = []

    def reset(self, env) -> None:
        self.policy.reset(env)

    def __call__(self, timestep) -> np.ndarray:
        action = self.policy(timestep)
        task = self.env.task
        if task.fsm.state == State.SEARCH_HOLE:
            q = self.env.physics.data.qpos[:7].copy()
            pos, _ = task.kinematics.fk(q)
            d = pos - task.fsm.contact_pos_m
            dx = task.kinematics.jacobian(q)[:3] @ (np.clip(action, -1.0, 1.0) * self.scale)
            self.records.append((d[0], d[1], dx[0], dx[1]))
        return action


def search_gain(records: np.ndarray) -> tuple[float, float, float]:
    """``(k, k_x, k_y)`` of ``dx = -k d`` fitted to ``records`` (N, 4): d_x, d_y, dx_x, dx_y."""
    d, dx = records[:, :2], records[:, 2:]
    k = -float(np.sum(d * dx) / np.sum(d * d))
    fit, *_ = np.linalg.lstsq(d, dx, rcond=None)  # dx = d @ fit
    return k, -float(fit[0, 0]), -float(fit[1, 1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="rfl.run directories (joint_feedback)")
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0, help="the hole sequence's seed")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    rows = []
    for run in args.runs:
        # The run's own action scale: the same action means the same joint offset.
        scale = np.asarray(OmegaConf.load(run / "config.yaml").residual.scale, float)
        cfg = compose_config(
            [
                "residual=joint_feedback",
                "uncertainty=position",
                f"seed={args.seed}",
                f"residual.scale=[{','.join(map(str, scale))}]",
            ]
        )
        env = build_env(cfg)  # a fresh env per run: the same hole sequence
        policy = RecordingPolicy(CheckpointPolicy(cfg, str(run), env), env, scale)
        table = pd.DataFrame(
            [run_episode(env, ep, args.seed, policy=policy).row for ep in range(args.episodes)]
        )
        k, k_x, k_y = search_gain(np.asarray(policy.records))
        rows.append(
            {
                "run": str(run),
                "episodes": args.episodes,
                "success_rate": float(table["success"].mean()),
                "hole_not_found": int((table["fsm_error"] == "search_hole: hole not found").sum()),
                "search_gain_k": k,
                "k_x": k_x,
                "k_y": k_y,
                "search_steps": len(policy.records),
                "seed": args.seed,
            }
        )
        print(
            f"[learned_gain] {run}: success {rows[-1]['success_rate']:.2f}, k {k:.2f} "
            f"(x {k_x:.2f}, y {k_y:.2f})",
            file=sys.stderr,
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out, index=False)
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
