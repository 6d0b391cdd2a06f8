"""The one-row-per-run table of rfl.analysis.runs, written by rfl.collect."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from rfl.analysis.collection import collect
from rfl.analysis.runs import RUN_COLUMNS
from tests.analysis.fake_sweep import (
    EVAL_EPISODES,
    FINAL_BONUS,
    ZERO_SHOT_SUCCESS,
    curve,
    write_run,
)


def _sweep(root: Path) -> Path:
    write_run(root / "position/hybrid/seed0", variant="hybrid", uncertainty="position", seed=0)
    write_run(root / "both/effort/seed1", variant="effort", uncertainty="both", seed=1,
              commit="0123456789abcdef")  # fmt: skip
    write_run(root / "both/effort/seed2", variant="effort", uncertainty="both", seed=2,
              done=False)  # fmt: skip
    return root


def test_runs_table_has_one_row_per_run_with_its_scores(tmp_path: Path):
    sweep = _sweep(tmp_path / "sweep")
    got = collect(
        sweep, allow=["--allow-missing-seeds", "--allow-unfinished", "--allow-mixed-commits"]
    )
    runs = pd.read_csv(sweep / "results_runs.csv", dtype={"git_commit": str})
    assert got.written[-1] == sweep / "results_runs.csv"
    assert tuple(runs.columns) == RUN_COLUMNS
    assert list(zip(runs["uncertainty"], runs["variant"], runs["seed"], strict=True)) == [
        ("both", "effort", 1), ("both", "effort", 2), ("position", "hybrid", 0),
    ]  # fmt: skip
    hybrid = runs.iloc[2]
    periodic = curve("hybrid", 0, EVAL_EPISODES)
    assert hybrid["controller_alone"] == pytest.approx(ZERO_SHOT_SUCCESS)
    assert hybrid["final"] == pytest.approx(periodic[-1] + FINAL_BONUS)
    # The last fifth of 200 episodes: the periodic points at 160 and after (only 200).
    assert hybrid["late"] == pytest.approx(periodic[-1]) and hybrid["late_points"] == 1
    assert hybrid["train_episodes"] == EVAL_EPISODES[-1] and hybrid["wall_s"] == 300.0
    assert hybrid["curriculum_pos_std_m"] == 0.016 and hybrid["curriculum_ori_std_rad"] == 0.0
    assert runs.iloc[0]["git_commit"] == "0123456"
    unfinished = runs.iloc[1]
    assert not unfinished["finished"] and pd.isna(unfinished["final"])
    assert unfinished["controller_alone"] == pytest.approx(ZERO_SHOT_SUCCESS)
