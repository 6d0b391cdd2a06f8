"""One row per run of a sweep, what its status table needs (``<stem>_runs.csv``).

``python -m rfl.collect`` writes it beside ``results.csv``: for each run, the commit it was
made at, its training episodes and wall time (s), the controller alone (the zero-shot
point), the final policy (empty while the run is unfinished), the mean of the periodic
points in the last fifth of training (``late``, as
:func:`rfl.analysis.findings.run_scores` has them) and where its training curriculum ended
(m and rad, the mean over its training environments).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from rfl.analysis.findings import run_scores

RUN_COLUMNS = (
    "uncertainty",
    "variant",
    "seed",
    "run_dir",
    "finished",
    "git_commit",
    "train_episodes",
    "wall_s",
    "controller_alone",
    "final",
    "late",
    "late_points",
    "curriculum_pos_std_m",
    "curriculum_ori_std_rad",
)
"""The columns of the runs table, in order."""

COMMIT_CHARS = 7
"""Characters of a run's git commit in the table."""
DECIMALS = 6
"""Decimals of the table's floats (success rates are counts over tens of episodes)."""


def run_table(metrics: pd.DataFrame, provenance: Mapping[str, Mapping[str, Any]]) -> pd.DataFrame:
    """The runs table (:data:`RUN_COLUMNS`), sorted by uncertainty, variant and seed.

    Args:
        metrics: the collected ``results.csv`` rows (one per point, every run).
        provenance: every run's ``provenance.json``, keyed by ``run_dir``.
    """
    scores = run_scores(metrics).set_index(["uncertainty", "variant", "seed"])
    rows = []
    for run_dir, run in metrics.groupby("run_dir", sort=False):
        run = run.sort_values("episode", kind="stable")
        evals = run[run["split"] == "eval"]
        train = run[run["split"] == "train"]
        first = run.iloc[0]
        key = (first["uncertainty"], first["variant"], int(first["seed"]))
        finished = bool(run["finished"].all()) if "finished" in run else True
        # An unfinished run's last point is a periodic one, not the final policy's.
        score = scores.loc[key] if finished and key in scores.index else None
        commit = str(provenance.get(str(run_dir), {}).get("git_commit") or "")
        rows.append(
            {
                "uncertainty": key[0],
                "variant": key[1],
                "seed": key[2],
                "run_dir": run_dir,
                "finished": finished,
                "git_commit": commit[:COMMIT_CHARS],
                "train_episodes": int(run["episode"].max()),
                "wall_s": float(run["wall_s"].max()),
                "controller_alone": float(evals.iloc[0]["success_rate"]) if len(evals) else None,
                "final": None if score is None else float(score["final"]),
                "late": None if score is None else float(score["late"]),
                "late_points": None if score is None else int(score["late_points"]),
                "curriculum_pos_std_m": float(train.iloc[-1]["pos_std"]) if len(train) else None,
                "curriculum_ori_std_rad": float(train.iloc[-1]["ori_std"]) if len(train) else None,
            }
        )
    table = pd.DataFrame(rows, columns=list(RUN_COLUMNS))
    table = table.sort_values(["uncertainty", "variant", "seed"], kind="stable")
    return table.reset_index(drop=True).round(DECIMALS)
