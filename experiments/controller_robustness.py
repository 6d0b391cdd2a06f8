"""Success of the controller alone against the hole's position std and orientation std.

Issue "controllers": the plain controllers must succeed without uncertainty and fail under
the paper's. For each controller (impedance, adaptive) this evaluates 50 episodes at each
position std (orientation 0) and each orientation std (position 0), with
``rfl.evaluate``'s machinery, and writes:

- ``results/controller_robustness/table.csv``: one row per (controller, axis, std);
- ``results/controller_robustness/success_vs_std.png`` (and ``.pdf``).

Usage: ``python experiments/controller_robustness.py [--episodes 50] [--workers 2]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

OUT_DIR = Path("results/controller_robustness")
POS_STDS_M = [0.0, 0.002, 0.004, 0.006, 0.008, 0.010, 0.012, 0.016, 0.020]
ORI_STDS_RAD = [0.0, 0.025, 0.05, 0.075, 0.1, 0.125, 0.15]


def _point(args: tuple[str, str, float, int, int]) -> dict[str, object]:
    controller, axis, std, episodes, seed = args
    import rfl  # noqa: F401
    from rfl.config import compose_config
    from rfl.sim import build_env
    from rfl.sim.episode import run_episode

    pos, ori = (std, 0.0) if axis == "pos" else (0.0, std)
    cfg = compose_config(
        [
            f"controller={controller}",
            "uncertainty=both",
            f"seed={seed}",
            f"uncertainty.eval.pos={pos}",
            f"uncertainty.eval.ori={ori}",
        ],
    )
    env = build_env(cfg)
    rows = [run_episode(env, e, seed).row for e in range(episodes)]
    table = pd.DataFrame(rows)
    return {
        "controller": controller,
        "axis": axis,
        "std": std,
        "episodes": episodes,
        "success_rate": float(table["success"].mean()),
        "max_penetration_mm": float(table["max_penetration_mm"].max()),
        "max_abs_torque": float(table["max_abs_torque"].max()),
        "max_torque_rate": float(table["max_torque_rate"].max()),
        "physics_warnings": int(table["physics_warnings"].sum()),
        "faults": int((table["fault"] != "").sum()),
    }


def plot(table: pd.DataFrame, out_stem: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), sharey=True)
    for ax, axis, unit, scale in ((axes[0], "pos", "mm", 1e3), (axes[1], "ori", "rad", 1.0)):
        for controller, group in table[table["axis"] == axis].groupby("controller"):
            group = group.sort_values("std")
            n = group["episodes"].to_numpy()
            p = group["success_rate"].to_numpy()
            err = np.sqrt(p * (1 - p) / n)  # binomial standard error
            ax.errorbar(group["std"] * scale, p, yerr=err, marker="o", capsize=3, label=controller)
        ax.set_xlabel(f"hole {'position' if axis == 'pos' else 'orientation'} std ({unit})")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate (controller alone)")
    axes[0].set_ylim(-0.03, 1.03)
    axes[1].legend()
    n_eps = int(table["episodes"].iloc[0])
    fig.suptitle(
        f"Controller alone, {n_eps} episodes a point (error bars: binomial s.e.)", fontsize=9
    )
    fig.tight_layout()
    fig.savefig(out_stem.with_suffix(".png"), dpi=120)
    fig.savefig(out_stem.with_suffix(".pdf"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    jobs = [
        (c, "pos", s, args.episodes, args.seed)
        for c in ("impedance", "adaptive")
        for s in POS_STDS_M
    ]
    jobs += [
        (c, "ori", s, args.episodes, args.seed)
        for c in ("impedance", "adaptive")
        for s in ORI_STDS_RAD
    ]
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for i, row in enumerate(pool.map(_point, jobs), 1):
            rows.append(row)
            print(
                f"[{i}/{len(jobs)}] {row['controller']} {row['axis']}={row['std']}: "
                f"success {row['success_rate']:.2f}  ({time.perf_counter() - start:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    table = pd.DataFrame(rows)
    table.to_csv(OUT_DIR / "table.csv", index=False)
    plot(table, OUT_DIR / "success_vs_std")
    print(
        f"wrote {OUT_DIR}/table.csv and success_vs_std.png in {time.perf_counter() - start:.0f} s"
    )


if __name__ == "__main__":
    main()
