"""Headroom of Fig. 3's variants: what a policy acting in ``move_to_preinsert`` can gain.

Fig. 3's policy acts only while the peg moves through the air to its pre-insert pose. Its
best possible action brings the peg over the hidden hole. This script replaces the learned
policy by an *oracle* that knows the episode's hole offset ``d`` = (hole - nominal) in x, y
(privileged: no robot knows it) and asks, per variant, what such an action gains over the
controller alone on the same holes:

- ``joint_feedback_preinsert``: feeds back ``dq = -k J(q)^+ [d_x, d_y, 0, 0, 0, 0]``, so the
  controller believes the tcp is ``k d`` short of where it is and moves it ``k d`` further;
- ``effort_b0``, ``effort_b10``, ``effort_b100``, ``effort_strict``: adds the joint torques
  ``J(q)^T [K k d_x, K k d_y, 0, 0, 0, 0]`` (``K``: the state machine's free-space
  translational stiffness), the force that holds the peg ``k d`` off the controller's
  set-point.

Actions are divided by ``residual.scale`` and clipped to [-1, 1], as a policy's are. Every
variant runs the same evaluation holes (1.6 cm position std, the seed's hole sequence).
If the success with the oracle equals the controller's alone, nothing a policy does in
``move_to_preinsert`` can matter, whatever it learns.

Usage::

    python experiments/fig3_headroom.py --episodes 40
    python experiments/fig3_headroom.py --episodes 40 --overrides fsm.anchor=entry \\
        --out results/fig3_headroom/oracle_anchor_entry.csv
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

OUT = Path("results/fig3_headroom/oracle.csv")
VARIANTS = ("effort_b0", "effort_b10", "effort_b100", "effort_strict", "joint_feedback_preinsert")


def oracle_policy(env, cfg, gain: float):
    """The oracle above for ``env`` (a callable timestep -> action (7,))."""
    scale = np.asarray(cfg.residual.scale, float)
    feedback = cfg.residual.name == "joint_feedback"
    stiffness = float(np.asarray(cfg.fsm.stiffness_free, float)[0])
    zero = np.zeros(7)

    def policy(timestep) -> np.ndarray:
        task = env.task
        if gain == 0.0 or task.fsm.state != State.MOVE_TO_PREINSERT:
            return zero
        q = env.physics.data.qpos[:7].copy()
        jacobian = task.kinematics.jacobian(q)
        d = np.asarray(task.hole_pose.offset_m, float)
        shift = np.array([gain * d[0], gain * d[1], 0.0, 0.0, 0.0, 0.0])
        if feedback:
            residual = -np.linalg.pinv(jacobian) @ shift
        else:
            residual = jacobian.T @ (stiffness * shift)
        return np.clip(residual / scale, -1.0, 1.0)

    return policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument(
        "--gain", type=float, default=1.0, help="k: the multiple of d to move (1: onto the hole)"
    )
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--overrides", nargs="*", default=[], help="more config overrides")
    args = parser.parse_args()
    if not 0.0 < args.gain <= 5.0:
        parser.error("--gain must be in (0, 5]")
    rows, holes = [], None
    for variant in args.variants:
        cfg = compose_config(
            [
                "experiment=fig3_vision",
                f"variant={variant}",
                "observation=proprio",  # the oracle reads no camera
                f"seed={args.seed}",
                *args.overrides,
            ]
        )
        for gain in (0.0, args.gain):
            env = build_env(cfg)  # a fresh env per case (eval stds): the same hole sequence
            policy = oracle_policy(env, cfg, gain)
            table = pd.DataFrame(
                [run_episode(env, ep, args.seed, policy=policy).row for ep in range(args.episodes)]
            )
            offsets = table[["hole_dx", "hole_dy"]].to_numpy()
            if holes is not None and not np.array_equal(offsets, holes):
                raise RuntimeError("the cases did not see the same holes; the comparison is void")
            holes = offsets
            errors = table["fsm_error"].fillna("").astype(str)
            rows.append(
                {
                    "variant": variant,
                    "policy": "oracle" if gain else "controller alone",
                    "gain": gain,
                    "episodes": args.episodes,
                    "success_rate": float(table["success"].mean()),
                    "hole_not_found": int(errors.str.contains("hole not found").sum()),
                    "pose_not_reached": int(errors.str.contains("pose not reached").sum()),
                    "seed": args.seed,
                    "overrides": " ".join(args.overrides),
                }
            )
            print(
                f"[fig3_headroom] {variant} {rows[-1]['policy']}: success "
                f"{rows[-1]['success_rate']:.2f} ({args.episodes} episodes)",
                file=sys.stderr,
                flush=True,
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(args.out, index=False)
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
