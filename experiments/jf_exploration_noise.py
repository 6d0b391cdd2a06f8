"""What PPO's exploration noise does to (joint_feedback, position) episodes before learning.

Issue "learning": PPO does not improve joint position feedback under position uncertainty
(``results/learning_ablation/README.md``). A policy-gradient step learns only from episodes
whose outcome the noise changed. This script runs the controller with *only* the policy's
initial exploration noise (zero mean, i.i.d. Gaussian per action dimension and 25 ms policy
step, ``std`` in action units, then clipped to [-1, 1] as in training) and, on the same holes
as the controller alone, counts

- ``gained`` / ``lost``: episodes the noise turned from failure to success and back;
- ``rms_dev_mm``: the RMS horizontal distance (mm) between the noisy and the noise-free tcp
  path during ``search_hole``, over the policy steps both have: how far the noise moves
  the peg while it searches.

Usage::

    python experiments/jf_exploration_noise.py --stds 0.2 0.37 0.6 --pos-std-mm 10 --episodes 60
    # -> results/learning_ablation/jf_exploration_noise_10mm.csv
    python experiments/jf_exploration_noise.py --pos-std-mm 16   # the eval difficulty
    python experiments/jf_exploration_noise.py --pos-std-mm 16 --hold-steps 10
    # -> ..._16mm_hold10.csv: each draw held for 10 policy steps (250 ms)

``0.2 = exp(-1.6)`` is the default initial std (``model.init_log_std=-1.6``), ``0.37`` is
``exp(-1.0)``. 10 mm is where the curriculum of the reference run spends its training
(``uncertainty=position`` eval is 16 mm).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.config import compose_config
from rfl.control.fsm import State
from rfl.sim import build_env
from rfl.sim.episode import run_episode

OUT_DIR = Path("results/learning_ablation")
TCP_SITE = "panda/peg/tcp"


def noisy_policy(
    env, std: float, rng: np.random.Generator, path: list[np.ndarray], hold_steps: int = 1
):
    """Zero-mean Gaussian actions (7,) of ``std``, each draw held for ``hold_steps`` policy
    steps (``model.noise_hold_steps``); logs the tcp's (x, y) in search_hole."""
    steps, noise = 0, np.zeros(7)

    def policy(timestep) -> np.ndarray:
        nonlocal steps, noise
        if env.task.fsm.state == State.SEARCH_HOLE:
            path.append(env.physics.named.data.site_xpos[TCP_SITE][:2].copy())
        if std == 0.0:
            return np.zeros(7)
        if steps % hold_steps == 0:
            noise = rng.normal(0.0, std, 7)
        steps += 1
        return np.clip(noise, -1.0, 1.0)

    return policy


def rms_deviation_mm(path: np.ndarray, reference: np.ndarray) -> float:
    """RMS distance (mm) of two (steps, 2) paths over their common steps (nan if none)."""
    n = min(len(path), len(reference))
    if n == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum((path[:n] - reference[:n]) ** 2, axis=1))) * 1e3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stds", type=float, nargs="+", default=[0.2, 0.37, 0.6])
    parser.add_argument("--pos-std-mm", type=float, default=10.0)
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--hold-steps",
        type=int,
        default=1,
        help="policy steps each noise draw is held (model.noise_hold_steps; 1: i.i.d.)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        help="default: results/learning_ablation/jf_exploration_noise_<pos>mm[_hold<N>].csv",
    )
    args = parser.parse_args()
    if any(s <= 0 for s in args.stds) or args.pos_std_mm < 0 or args.episodes < 1:
        parser.error("--stds must be > 0, --pos-std-mm >= 0 and --episodes >= 1")
    if args.hold_steps < 1:
        parser.error("--hold-steps must be >= 1")
    if args.out is None:
        hold = f"_hold{args.hold_steps}" if args.hold_steps > 1 else ""
        args.out = OUT_DIR / f"jf_exploration_noise_{args.pos_std_mm:g}mm{hold}.csv"
    cfg = compose_config(["residual=joint_feedback", "uncertainty=position", f"seed={args.seed}"])
    stds = [0.0, *args.stds]
    envs = {}
    for std in stds:  # one env per std, each re-seeded alike: the same hole sequence
        envs[std] = build_env(cfg)
        envs[std].task.set_uncertainty(args.pos_std_mm * 1e-3, 0.0)
    success = {std: np.zeros(args.episodes, bool) for std in stds}
    deviation = {std: np.zeros(args.episodes) for std in stds}
    for ep in range(args.episodes):
        paths = {}
        for std, env in envs.items():
            path: list[np.ndarray] = []
            rng = np.random.default_rng([args.seed, ep])
            policy = noisy_policy(env, std, rng, path, args.hold_steps)
            row = run_episode(env, ep, args.seed, policy=policy).row
            success[std][ep] = bool(row["success"])
            paths[std] = np.asarray(path).reshape(-1, 2)
        for std in stds:
            deviation[std][ep] = rms_deviation_mm(paths[std], paths[0.0])
        print(f"[jf_exploration_noise] episode {ep + 1}/{args.episodes}", flush=True)
    base = success[0.0]
    rows = [
        {
            "noise_std": std,
            "hold_steps": args.hold_steps,
            "pos_std_mm": args.pos_std_mm,
            "episodes": args.episodes,
            "success": float(success[std].mean()),
            "gained": int((success[std] & ~base).sum()),
            "lost": int((~success[std] & base).sum()),
            "rms_dev_mm": float(np.nanmean(deviation[std])),
        }
        for std in stds
    ]
    table = pd.DataFrame(rows)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.out, index=False)
    print(table.to_string(index=False))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
