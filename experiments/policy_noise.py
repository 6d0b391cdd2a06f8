"""A trained policy's mean action against its exploration (training) policy, on the same holes.

Training episodes sample the policy's Gaussian (its exploration noise); evaluation episodes
take its mean action. This script runs a finished run's final policy (``policy.pt``) both
ways on the same holes (``--episodes`` hole draws at the run's evaluation difficulty,
``uncertainty.eval``, or at ``--pos-std-mm`` / ``--ori-std-rad``) and counts successes per
way, and the holes that only one way solved.

Usage::

    python experiments/policy_noise.py results/sweeps/paper/fig7_protocol/seed0 \
        results/sweeps/paper/fig7_protocol/seed1 --episodes 50
    # -> a Markdown table; --out FILE.csv writes one row per (run, episode)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

import rfl  # noqa: F401  (headless GL before mujoco)
from rfl.learn.checkpoint import load_checkpoint
from rfl.learn.rollout import EpisodeJob, EpisodeRunner

HOLE_ENV_ID = 5000
"""Environment id of the hole draws: none of a run's own training or evaluation envs."""


def compare_run(run_dir: Path, episodes: int, pos_std_m: float | None, ori_std_rad: float | None):
    """One row per episode: the hole's index and whether the mean and the sampled policy
    succeeded on it."""
    cfg = OmegaConf.load(run_dir / "config.yaml")
    cfg.scale.workers = 0
    pos = float(cfg.uncertainty.eval.pos) if pos_std_m is None else pos_std_m
    ori = float(cfg.uncertainty.eval.ori) if ori_std_rad is None else ori_std_rad
    runner = EpisodeRunner(cfg)
    state = load_checkpoint(run_dir / "policy.pt", required=("model",))
    assert state is not None, f"no policy.pt in {run_dir}"
    runner.load_weights(state["model"])
    rows = []
    for episode in range(episodes):
        mean = runner.run(EpisodeJob("eval", HOLE_ENV_ID, episode, pos, ori))
        sampled = runner.run(EpisodeJob("train", HOLE_ENV_ID, episode, pos, ori))
        rows.append(
            {
                "run_dir": str(run_dir),
                "episode": episode,
                "pos_std_m": pos,
                "ori_std_rad": ori,
                "mean_success": int(mean.success),
                "sampled_success": int(sampled.success),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="finished run directories")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--pos-std-mm", type=float, default=None)
    parser.add_argument("--ori-std-rad", type=float, default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    pos = None if args.pos_std_mm is None else args.pos_std_mm * 1e-3
    rows = []
    for run in args.runs:
        rows += compare_run(run, args.episodes, pos, args.ori_std_rad)
        print(f"[policy_noise] {run}: done", flush=True)
    table = pd.DataFrame(rows)
    print("| run | holes | mean action | sampled (training) policy | only mean | only sampled |")
    print("|---|---|---|---|---|---|")
    for run, g in table.groupby("run_dir", sort=False):
        only_mean = int(((g["mean_success"] == 1) & (g["sampled_success"] == 0)).sum())
        only_sampled = int(((g["mean_success"] == 0) & (g["sampled_success"] == 1)).sum())
        print(
            f"| {run} | {len(g)} | {g['mean_success'].mean():.2f} | "
            f"{g['sampled_success'].mean():.2f} | {only_mean} | {only_sampled} |"
        )
    if args.out:
        table.to_csv(args.out, index=False)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
