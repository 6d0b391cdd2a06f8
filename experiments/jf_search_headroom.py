"""Headroom of joint position feedback under position uncertainty: a hand-made residual.

Issue "learning" asks PPO to improve (joint_feedback, position) by 0.25. Every failure of the
controller there is "search_hole: hole not found": its spiral ends before it reaches a far
hole. This script measures what a *blind* joint-feedback residual can gain without learning:
during ``search_hole`` it feeds back the joint offset

    dq = -k J(q)^+ [d_x, d_y, 0, 0, 0, 0],   d = tcp position - first-contact position,

which makes the controller believe the tcp is k d nearer the spiral's centre than it is, so
the real search pattern is the state machine's spiral magnified 1 / (1 - k) (k < 1). It uses
only what the learned policy observes (the tcp position relative to the first contact) and
the controller's own kinematic model; the action is ``dq / residual.scale`` clipped to
[-1, 1], as a policy's would be. Each gain runs the same evaluation holes
(``uncertainty=position``'s eval std, the seed's hole sequence).

Usage::

    python experiments/jf_search_headroom.py --gains 0 0.5 0.6 0.7 0.8 0.85 0.9 --episodes 60
    # -> results/learning_ablation/jf_search_headroom.csv
    python experiments/jf_search_headroom.py --gains 0.7 0.8 0.9 \
        --overrides "residual.scale=[0.1,0.1,0.1,0.1,0.15,0.15,0.15]" \
        --out results/learning_ablation/jf_search_headroom_jscale0.1.csv
    python experiments/jf_search_headroom.py --gains 0.5 0.7 --gain-y 0 \
        --out results/learning_ablation/jf_search_headroom_x_only.csv
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.config import compose_config
from rfl.control.fsm import State
from rfl.sim import build_env
from rfl.sim.episode import run_episode

OUT = Path("results/learning_ablation/jf_search_headroom.csv")


def magnifying_policy(env, gain: float, scale: np.ndarray, gain_y: float | None = None):
    """The residual above for ``env`` (a callable timestep -> action (7,)); ``gain_y``, if
    given, replaces the gain along y (the trained policies' gains are uneven)."""
    k_y = gain if gain_y is None else gain_y
    zero = np.zeros(7)

    def policy(timestep) -> np.ndarray:
        task = env.task
        if (gain == 0.0 and k_y == 0.0) or task.fsm.state != State.SEARCH_HOLE:
            return zero
        q = env.physics.data.qpos[:7].copy()
        pos, _ = task.kinematics.fk(q)
        d = pos - task.fsm.contact_pos_m
        twist = np.array([-gain * d[0], -k_y * d[1], 0.0, 0.0, 0.0, 0.0])
        dq = np.linalg.pinv(task.kinematics.jacobian(q)) @ twist
        return np.clip(dq / scale, -1.0, 1.0)

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gains", type=float, nargs="+", default=[0.0, 0.5, 0.7])
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument(
        "--gain-y", type=float, default=None, help="the gain along y (default: each --gains)"
    )
    parser.add_argument(
        "--overrides",
        nargs="*",
        default=[],
        help="more config overrides, e.g. residual.scale=[0.1,0.1,0.1,0.1,0.15,0.15,0.15]",
    )
    args = parser.parse_args()
    if any(not 0.0 <= g < 1.0 for g in args.gains):
        parser.error("--gains must be in [0, 1): the magnification is 1 / (1 - k)")
    if args.gain_y is not None and not 0.0 <= args.gain_y < 1.0:
        parser.error("--gain-y must be in [0, 1)")
    cfg = compose_config(
        ["residual=joint_feedback", "uncertainty=position", f"seed={args.seed}", *args.overrides]
    )
    scale = np.asarray(cfg.residual.scale, float)
    rows, holes = [], None
    for gain in args.gains:
        env = build_env(cfg)  # a fresh env per gain: the same hole sequence
        policy = magnifying_policy(env, gain, scale, args.gain_y)
        outcomes = [
            run_episode(env, ep, args.seed, policy=policy).row for ep in range(args.episodes)
        ]
        table = pd.DataFrame(outcomes)
        offsets = table[["hole_dx", "hole_dy"]].to_numpy()
        if holes is not None and not np.array_equal(offsets, holes):
            raise RuntimeError("the gains did not see the same holes; the comparison is void")
        holes = offsets
        not_found = int((table["fsm_error"] == "search_hole: hole not found").sum())
        rows.append(
            {
                "gain": gain,
                "gain_y": gain if args.gain_y is None else args.gain_y,
                "magnification": 1.0 / (1.0 - gain),
                "episodes": args.episodes,
                "success_rate": float(table["success"].mean()),
                "hole_not_found": not_found,
                "seed": args.seed,
            }
        )
        print(
            f"[headroom] k={gain:.2f} (y {rows[-1]['gain_y']:.2f}): "
            f"success {rows[-1]['success_rate']:.2f}, hole not found {not_found}/{args.episodes}",
            file=sys.stderr,
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out, index=False)
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
