"""The paired findings and the binomial interval of rfl.analysis.findings / rfl.findings."""

from __future__ import annotations

import pandas as pd
import pytest

from rfl.analysis.findings import (
    FINDINGS,
    clopper_pearson,
    findings_table,
    overall_verdicts,
    protocol_table,
    run_scores,
)
from rfl.findings import main


def _run(variant: str, unc: str, seed: int, periodic: list[float], final: float) -> list[dict]:
    """Rows of one run: periodic 20-episode points every 100 episodes, then the final one."""
    rows = [
        {"split": "eval", "uncertainty": unc, "variant": variant, "seed": seed,
         "episode": 100 * i, "success_rate": s, "episodes": 20,
         "run_dir": f"{unc}/{variant}/seed{seed}"}
        for i, s in enumerate(periodic)
    ]  # fmt: skip
    rows.append({**rows[-1], "episode": 100 * len(periodic), "success_rate": final,
                 "episodes": 50})  # fmt: skip
    rows.append({**rows[0], "split": "train", "success_rate": 0.99})  # never read
    return rows


def _results(gap: float, noise: list[float]) -> pd.DataFrame:
    rows = []
    for seed, eps in enumerate(noise):
        rows += _run("hybrid", "both", seed, [0.0] * 8 + [0.5 + gap + eps] * 2, 0.6)
        rows += _run("effort", "both", seed, [0.0] * 8 + [0.5] * 2, 0.6 - gap)
    return pd.DataFrame(rows)


def test_late_score_is_the_mean_of_the_last_fifth_without_the_final_point():
    scores = run_scores(pd.DataFrame(_run("hybrid", "both", 3, [0.1] * 8 + [0.4, 0.6], 0.9)))
    row = scores.iloc[0]
    assert row["late"] == pytest.approx(0.5) and row["late_points"] == 2
    assert row["final"] == pytest.approx(0.9) and row["seed"] == 3


@pytest.mark.parametrize(
    ("gap", "expected"), [(0.2, "reproduced"), (-0.2, "not reproduced"), (0.0, "inconclusive")]
)
def test_verdict_follows_the_paired_interval(gap, expected):
    table = findings_table(_results(gap, [0.05, -0.05, 0.02, -0.02, 0.0]))
    row = table[(table["better"] == "hybrid") & (table["worse"] == "effort")].iloc[0]
    assert row["verdict"] == expected and row["seeds"] == 5 and row["seed_list"] == "0 1 2 3 4"
    assert row["mean_diff_late"] == pytest.approx(gap, abs=1e-12)
    assert row["ci_low_late"] <= gap <= row["ci_high_late"]
    assert row["mean_diff_final"] == pytest.approx(gap)


def test_only_findings_with_both_variants_are_compared():
    table = findings_table(_results(0.1, [0.0, 0.01]))
    assert set(table["finding"]) == {"F4"} and len(table) == 1
    assert table["verdict"].tolist() == ["too few seeds (< 5)"]  # 2 paired seeds
    assert {f.key for f in FINDINGS} == {"F1", "F2", "F3", "F4", "F5"}


def test_runs_without_a_late_point_are_read_on_their_final_point_only():
    # Points at episodes 0 and 100, the final one at 200: none in the last fifth (>= 160).
    rows = []
    for seed in range(5):
        rows += _run("hybrid", "both", seed, [0.0, 0.1], 0.6)
        rows += _run("effort", "both", seed, [0.0, 0.1], 0.4)
    row = findings_table(pd.DataFrame(rows)).iloc[0]
    assert row["verdict"].startswith("no late points") and row["seeds"] == 5
    assert pd.isna(row["mean_diff_late"]) and row["diff_late"] == ""
    assert row["mean_diff_final"] == pytest.approx(0.2)


def test_clopper_pearson_matches_the_beta_quantiles():
    # scipy.stats.beta.ppf(0.025, 23, 3), beta.ppf(0.975, 24, 2)
    assert clopper_pearson(23, 25) == pytest.approx((0.7396941578947858, 0.9901604099812025))
    assert clopper_pearson(0, 25) == (0.0, pytest.approx(0.13718517153071247))
    assert clopper_pearson(25, 25) == (pytest.approx(0.8628148284692876), 1.0)
    with pytest.raises(ValueError):
        clopper_pearson(26, 25)


def test_protocol_table_pools_seeds_against_the_paper():
    rows = _run("hybrid", "hardware", 0, [0.5], 0.4) + _run("hybrid", "hardware", 1, [0.5], 0.5)
    for row in rows:
        row["episodes"] = 25 if row["episodes"] == 50 else row["episodes"]
    table = protocol_table(pd.DataFrame(rows)).set_index("seed")
    assert table.loc["0", "successes"] == 10 and table.loc["pooled", "trials"] == 50
    assert table.loc["pooled", "successes"] == 10 + round(0.5 * 25)
    assert table.loc["pooled", "verdict"] == "not reproduced"


def test_cli_prints_the_table_and_refuses_a_missing_file(tmp_path, capsys):
    path = tmp_path / "results.csv"
    _results(0.2, [0.0, 0.01, -0.01, 0.02, -0.02]).to_csv(path, index=False)
    assert main([str(path), "--out", str(tmp_path / "f.csv")]) == 0
    out = capsys.readouterr().out
    assert "| F4 | both | hybrid - effort | 5 (0 1 2 3 4) |" in out and "reproduced" in out
    assert "| F4 | 5 | 1 | 0 | 0 | incomplete (1 of 5 comparisons read) |" in out
    assert pd.read_csv(tmp_path / "f.csv")["verdict"].tolist() == ["reproduced"]
    assert main([str(tmp_path / "absent.csv")]) == 2


def _table(key: str, verdicts: list[str]) -> pd.DataFrame:
    return pd.DataFrame({"finding": [key] * len(verdicts), "verdict": verdicts})


@pytest.mark.parametrize(
    ("verdicts", "expected"),
    [
        (["reproduced"] * 5, "reproduced"),
        (["reproduced"] * 4 + ["inconclusive"], "inconclusive"),
        (["reproduced"] * 3 + ["inconclusive", "not reproduced"], "not reproduced"),
        (["reproduced"] * 4 + ["too few seeds (< 5)"], "incomplete (4 of 5 comparisons read)"),
        (["reproduced"] * 4, "incomplete (4 of 5 comparisons read)"),
    ],
)
def test_a_finding_of_several_comparisons_is_read_as_a_whole(verdicts, expected):
    overall = overall_verdicts(pd.concat([_table("F4", verdicts), _table("F2", ["inconclusive"])]))
    rows = overall.set_index("finding")
    assert rows.loc["F4", "overall"] == expected and rows.loc["F4", "comparisons"] == 5
    assert rows.loc["F4", "reproduced"] == verdicts.count("reproduced")
    assert rows.loc["F2", "overall"] == "inconclusive" and rows.loc["F2", "comparisons"] == 1
    assert list(overall["finding"]) == ["F2", "F4"]  # FINDINGS' order; F1, F3, F5 absent
