"""A Markdown table of a collected sweep: per (uncertainty, variant), the controller alone
(the first evaluation point) and the final policy (the last one), per seed and on average,
with the wall time per run.

Usage::

    python -m rfl.collect results/sweeps/quick/fig5_contact --finished-only ...
    python experiments/sweep_table.py results/sweeps/quick/fig5_contact/results.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def sweep_table(results: pd.DataFrame) -> pd.DataFrame:
    """One row per (uncertainty, variant): seeds, zero-shot and final success, wall time.

    Args:
        results: a ``results.csv`` of ``rfl.collect`` (one row per evaluation point).
    """
    evals = results[results["split"] == "eval"].sort_values(["run_dir", "episode"])
    per_run = evals.groupby(["uncertainty", "variant", "seed", "run_dir"], as_index=False).agg(
        zero_shot=("success_rate", "first"),
        final=("success_rate", "last"),
        episodes=("episode", "max"),
    )
    wall = results.groupby("run_dir")["wall_s"].max()
    per_run["wall_s"] = per_run["run_dir"].map(wall)
    rows = []
    for (unc, variant), g in per_run.groupby(["uncertainty", "variant"]):
        g = g.sort_values("seed")
        rows.append(
            {
                "uncertainty": unc,
                "variant": variant,
                "seeds": " ".join(str(s) for s in g["seed"]),
                "controller alone": f"{g['zero_shot'].mean():.2f}",
                "final": f"{g['final'].mean():.2f}",
                "final per seed": " ".join(f"{v:.2f}" for v in g["final"]),
                "gain": f"{(g['final'] - g['zero_shot']).mean():+.2f}",
                "training episodes": int(g["episodes"].max()),
                "wall per run (s)": " ".join(f"{v:.0f}" for v in g["wall_s"]),
            }
        )
    return pd.DataFrame(rows).sort_values("final", ascending=False, key=lambda c: c.astype(float))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, help="a results.csv written by rfl.collect")
    args = parser.parse_args()
    print(markdown(sweep_table(pd.read_csv(args.results))))


def markdown(table: pd.DataFrame) -> str:
    """``table`` as a Markdown table."""
    lines = ["| " + " | ".join(table.columns) + " |", "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in table.itertuples(False)]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
