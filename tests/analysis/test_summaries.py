"""Summaries of collected runs: aligned curves, mean and IQM bands, curriculum steps, Table I."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rfl.analysis import loading, summaries, table1
from rfl.analysis.schema import ResultsError
from tests.analysis.fake_sweep import (
    EVAL_EPISODES,
    FINAL_BONUS,
    SEEDS,
    UNCERTAINTIES,
    VARIANTS,
    ZERO_SHOT_SUCCESS,
    curve,
)

# --- summaries ------------------------------------------------------------------------------


def test_align_curves_exact_schedule(sweep: Path):
    df = loading.load_metrics(sweep)
    g = df[(df["variant"] == "hybrid") & (df["uncertainty"] == "both") & (df["split"] == "eval")]
    episodes, scores, runs = summaries.align_curves(g)
    assert list(episodes) == list(EVAL_EPISODES)
    assert scores.shape == (len(SEEDS), len(EVAL_EPISODES))
    assert len(runs) == len(SEEDS)


def test_align_curves_bins_different_schedules_and_drops_incomplete_bins():
    rows = pd.DataFrame(
        {
            "run_dir": ["a"] * 4 + ["b"] * 3,
            "episode": [0, 50, 100, 150, 0, 48, 97],
            "success_rate": [0.1, 0.3, 0.5, 0.7, 0.2, 0.4, 0.6],
        }
    )
    episodes, scores, runs = summaries.align_curves(rows)
    assert list(episodes) == [0, 50, 100]  # 150: run b never got there
    assert runs == ["a", "b"]
    np.testing.assert_allclose(scores, [[0.1, 0.3, 0.5], [0.2, 0.4, 0.6]])


def test_episode_bins():
    got = summaries.episode_bins(np.array([0, 1, 50, 51, 100]), 50)
    assert list(got) == [0, 50, 50, 100, 100]


def test_summarize_curves_mean_matches_hand_computation(sweep: Path):
    df = loading.load_metrics(sweep)
    s = summaries.summarize_curves(df, std_factor=0.25)
    # The curve's points, and the final evaluation of each (variant, uncertainty) apart.
    assert len(s) == len(VARIANTS) * len(UNCERTAINTIES) * (len(EVAL_EPISODES) + 1)
    final = s[s["final"]]
    assert len(final) == len(VARIANTS) * len(UNCERTAINTIES)
    assert (final["episode"] == EVAL_EPISODES[-1]).all()
    last = [curve("effort", seed, EVAL_EPISODES)[-1] + FINAL_BONUS for seed in SEEDS]
    row = final[(final["variant"] == "effort") & (final["uncertainty"] == "position")]
    assert row["center"].item() == pytest.approx(np.mean(last))
    curve_rows = s[~s["final"]]
    assert curve_rows.groupby(["variant", "uncertainty"])["episode"].max().eq(200).all()
    row = s[(s["variant"] == "effort") & (s["uncertainty"] == "position") & (s["episode"] == 100)]
    values = [curve("effort", seed, [100])[0] for seed in SEEDS]
    assert row["center"].item() == pytest.approx(np.mean(values))
    assert row["upper"].item() - row["center"].item() == pytest.approx(0.25 * np.std(values))
    assert s.loc[s["episode"] == 0, "center"].to_numpy() == pytest.approx(ZERO_SHOT_SUCCESS)


def test_summarize_curves_iqm_needs_rng_and_gives_intervals(sweep: Path):
    df = loading.load_metrics(sweep)
    with pytest.raises(ValueError, match="rng"):
        summaries.summarize_curves(df, statistic="iqm")
    s = summaries.summarize_curves(
        df, statistic="iqm", n_bootstrap=200, rng=np.random.default_rng(0)
    )
    assert (s["lower"] <= s["center"] + 1e-12).all() and (s["center"] <= s["upper"] + 1e-12).all()


def test_summarize_curves_unknown_split(sweep: Path):
    with pytest.raises(ResultsError, match="split 'test'"):
        summaries.summarize_curves(loading.load_metrics(sweep), split="test")


def test_summarize_curriculum_holds_steps_and_averages(sweep: Path):
    s = summaries.summarize_curriculum(loading.load_curriculum(sweep))
    assert set(s["quantity"]) == {"pos_std", "ori_std"}
    pos = s[(s["uncertainty"] == "position") & (s["quantity"] == "pos_std")]
    assert pos["n_histories"].unique().tolist() == [len(SEEDS) * 2]
    ori = s[(s["uncertainty"] == "position") & (s["quantity"] == "ori_std")]
    assert (ori["center"] == 0.0).all()
    # An environment's episode 25 is the run's training episode 50 (2 training envs).
    raw = loading.load_curriculum(sweep)
    assert pos["episode"].max() == 2 * raw["episode"].max()
    assert set(pos["episode"]) == {2 * e for e in raw["episode"].unique()}
    assert (pos["center"] > 0.0).all()


def test_hold_is_a_step_function():
    got = summaries._hold(
        np.array([0, 10, 20]), np.array([1.0, 2.0, 3.0]), np.array([0, 5, 10, 25])
    )
    assert list(got) == [1.0, 1.0, 2.0, 3.0]


def test_table1_data_matches_the_paper():
    t = table1.table1_data()
    assert list(t.columns) == ["position", "orientation", "both"]
    assert t.loc[("pos_std_m", "eval")].tolist() == pytest.approx([0.016, 0.0, 0.015])
    assert t.loc[("ori_std_rad", "initial")].tolist() == pytest.approx([0.0, 0.05, 0.05])
    assert t.loc[("ori_std_rad", "eval")].tolist() == pytest.approx([0.0, 0.15, 0.1])
    assert t.loc[("success_rate_bounds", "")].tolist() == [(0.6, 0.7)] * 3
