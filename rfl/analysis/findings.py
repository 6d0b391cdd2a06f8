"""The paper's findings as paired comparisons of variants over seeds, and their verdicts.

A finding (:data:`FINDINGS`) claims that variant A does better than variant B in one
uncertainty setting. Its test pairs the runs of A and B by seed (a seed draws the same
evaluation holes in every variant: :func:`rfl.learn.rollout.episode_seeds`) and takes, per
seed, the difference A - B of two scores of a run (success rates, unitless):

- ``final``: the last evaluation point (the final policy, ``scale.final_eval_episodes``);
- ``late``: the mean of the periodic evaluation points in the last fifth of training
  (episode >= 0.8 x the run's training episodes), the final point excluded.

The mean paired difference gets a 95 % percentile bootstrap interval over seeds
(:func:`rfl.analysis.stats.stratified_bootstrap_ci` on the differences: seeds resampled
with replacement). The verdict reads the ``late`` interval (more evaluation episodes than
the final point): above 0, *reproduced*; below 0, *not reproduced* (the opposite
ordering); otherwise *inconclusive*; with fewer than :data:`MIN_SEEDS` paired seeds, no
verdict. The ``final`` interval is reported beside it. A finding with several comparisons
(F1, F4) is read as a whole by :func:`overall_verdicts`.

Fig. 7's finding (F6) is one success rate against the paper's: :func:`clopper_pearson`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from rfl.analysis.stats import mean_per_condition, stratified_bootstrap_ci

MIN_SEEDS = 5
"""Paired seeds a verdict needs (the quick-scale sweeps' count); with fewer, a percentile
bootstrap over seeds has too few distinct resamples to mean anything."""
LATE_FRACTION = 0.2
"""The ``late`` score averages the evaluation points of this last fraction of training."""
N_BOOTSTRAP = 10_000
CONFIDENCE = 0.95
VERDICTS = ("reproduced", "not reproduced", "inconclusive")
"""The readings of a comparison with enough seeds (:func:`verdict`)."""


@dataclass(frozen=True)
class Finding:
    """The claim that ``better`` beats ``worse`` in ``uncertainty`` (a results.csv setting)."""

    key: str
    claim: str
    uncertainty: str
    better: str
    worse: str


FINDINGS: tuple[Finding, ...] = (
    Finding(
        "F1",
        "b0 beats b10 (buffer steps undo the residual action)",
        "position",
        "effort_b0",
        "effort_b10",
    ),
    Finding("F1", "b10 beats b100", "position", "effort_b10", "effort_b100"),
    Finding("F1", "b0 beats the strict state machine", "position", "effort_b0", "effort_strict"),
    Finding(
        "F1",
        "joint position feedback beats b0 (feedback is not undone)",
        "position",
        "joint_feedback_preinsert",
        "effort_b0",
    ),
    Finding(
        "F2",
        "position: joint position feedback beats joint effort action",
        "position",
        "joint_feedback",
        "effort",
    ),
    Finding(
        "F3",
        "orientation: joint effort action beats joint position feedback",
        "orientation",
        "effort",
        "joint_feedback",
    ),
    *(
        Finding("F4", f"both: joint space hybrid beats {name}", "both", "hybrid", variant)
        for variant, name in (
            ("effort", "joint effort action"),
            ("wrench", "end-effector wrench"),
            ("joint_feedback", "joint position feedback"),
            ("pose_feedback", "end-effector pose feedback"),
            ("scratch", "learning from scratch"),
        )
    ),
    Finding(
        "F5",
        "both: the curriculum beats training at the evaluation difficulty",
        "both",
        "hybrid",
        "hybrid_fixed",
    ),
)
"""The comparisons of the paper's Fig. 3 (F1: §V-B) and Fig. 5 (F2-F5: §V-A)."""


def run_scores(results: pd.DataFrame) -> pd.DataFrame:
    """One row per run: uncertainty, variant, seed, ``final`` and ``late`` success rates.

    Args:
        results: a ``results.csv`` of ``python -m rfl.collect`` (one row per point).
    """
    evals = results[results["split"] == "eval"].sort_values(["run_dir", "episode"], kind="stable")
    rows = []
    for (unc, variant, seed), run in evals.groupby(["uncertainty", "variant", "seed"]):
        final = run.iloc[-1]
        periodic = run.iloc[:-1]
        late = periodic[periodic["episode"] >= (1.0 - LATE_FRACTION) * float(final["episode"])]
        rows.append(
            {
                "uncertainty": unc,
                "variant": variant,
                "seed": int(seed),
                "final": float(final["success_rate"]),
                "late": float(late["success_rate"].mean()) if len(late) else math.nan,
                "late_points": len(late),
            }
        )
    return pd.DataFrame(rows)


def verdict(lower: float, upper: float) -> str:
    """The reading of a difference's interval (module docstring)."""
    reproduced, not_reproduced, inconclusive = VERDICTS
    if lower > 0.0:
        return reproduced
    if upper < 0.0:
        return not_reproduced
    return inconclusive


def compare(scores: pd.DataFrame, finding: Finding, seed: int = 0) -> dict[str, object] | None:
    """The paired test of ``finding`` on :func:`run_scores`' table; None without both variants.

    Returns the finding, the seeds both variants have (their count and, in the order of the
    per-seed differences, their list), each variant's mean ``late`` and
    ``final`` score, the mean paired differences with their intervals, and the verdict.
    """
    setting = scores[scores["uncertainty"] == finding.uncertainty]
    a = setting[setting["variant"] == finding.better].set_index("seed")
    b = setting[setting["variant"] == finding.worse].set_index("seed")
    seeds = sorted(set(a.index) & set(b.index))
    if not seeds:
        return None
    row: dict[str, object] = {
        "finding": finding.key,
        "claim": finding.claim,
        "uncertainty": finding.uncertainty,
        "better": finding.better,
        "worse": finding.worse,
        "seeds": len(seeds),
        "seed_list": " ".join(str(int(s)) for s in seeds),
    }
    rng = np.random.default_rng(seed)
    paired: dict[str, int] = {}
    for score in ("late", "final"):
        # A run too short for a periodic point in its last fifth has no late score (NaN).
        both = np.isfinite(a.loc[seeds, score].to_numpy()) & np.isfinite(
            b.loc[seeds, score].to_numpy()
        )
        kept = [s for s, ok in zip(seeds, both, strict=True) if ok]
        paired[score] = len(kept)
        diff = a.loc[kept, score].to_numpy() - b.loc[kept, score].to_numpy()
        row[f"better_{score}"] = float(a.loc[kept, score].mean()) if kept else math.nan
        row[f"worse_{score}"] = float(b.loc[kept, score].mean()) if kept else math.nan
        row[f"diff_{score}"] = ", ".join(f"{d:+.2f}" for d in diff)
        for key in ("mean_diff", "ci_low", "ci_high"):
            row[f"{key}_{score}"] = math.nan
        if kept:
            ci = stratified_bootstrap_ci(
                diff, mean_per_condition, rng=rng, n_bootstrap=N_BOOTSTRAP, confidence=CONFIDENCE
            )
            row[f"mean_diff_{score}"] = float(ci.point)
            row[f"ci_low_{score}"] = float(ci.lower)
            row[f"ci_high_{score}"] = float(ci.upper)
    if paired["late"] == 0:
        row["verdict"] = "no late points (training too short for its last fifth)"
    elif paired["late"] < MIN_SEEDS:
        row["verdict"] = f"too few seeds (< {MIN_SEEDS})"
    else:
        row["verdict"] = verdict(float(row["ci_low_late"]), float(row["ci_high_late"]))
    return row


def findings_table(results: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """Every finding of :data:`FINDINGS` that ``results`` has both variants of."""
    scores = run_scores(results)
    rows = [compare(scores, finding, seed) for finding in FINDINGS]
    return pd.DataFrame([r for r in rows if r is not None])


def overall_verdicts(table: pd.DataFrame) -> pd.DataFrame:
    """One row per finding of :func:`findings_table`: its comparisons' verdicts combined.

    A finding holds every comparison :data:`FINDINGS` lists under its key (F1 four, F4 five).
    Its overall verdict: *reproduced* where every comparison is, *not reproduced* where any
    is, else *inconclusive*; *incomplete* while a comparison is missing or has too few seeds.
    """
    reproduced, not_reproduced, inconclusive = VERDICTS
    rows = []
    for key in dict.fromkeys(f.key for f in FINDINGS):
        expected = sum(f.key == key for f in FINDINGS)
        verdicts = table.loc[table["finding"] == key, "verdict"].tolist() if len(table) else []
        if not verdicts:
            continue
        read = [v for v in verdicts if v in VERDICTS]
        if len(read) < expected:
            overall = f"incomplete ({len(read)} of {expected} comparisons read)"
        elif all(v == reproduced for v in read):
            overall = reproduced
        elif not_reproduced in read:
            overall = not_reproduced
        else:
            overall = inconclusive
        rows.append(
            {
                "finding": key,
                "comparisons": expected,
                **{v: read.count(v) for v in VERDICTS},
                "overall": overall,
            }
        )
    return pd.DataFrame(rows)


def _binomial_cdf(k: int, n: int, p: float) -> float:
    return sum(math.comb(n, i) * p**i * (1.0 - p) ** (n - i) for i in range(k + 1))


def _bisect(fn, target: float, lo: float = 0.0, hi: float = 1.0) -> float:
    """The p in [lo, hi] where the decreasing ``fn(p)`` equals ``target`` (to 1e-12)."""
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if fn(mid) > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def clopper_pearson(
    successes: int, trials: int, confidence: float = CONFIDENCE
) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval of a binomial success probability.

    Args:
        successes: successful trials, 0 <= successes <= trials.
        trials: trials, > 0.

    Returns:
        (lower, upper), the ``confidence`` interval of the success probability.
    """
    if trials <= 0 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials > 0, got {successes}/{trials}")
    alpha = 1.0 - confidence
    # P(X >= k | lower) = alpha / 2 and P(X <= k | upper) = alpha / 2; both cdfs decrease in p.
    lower = (
        0.0
        if successes == 0
        else _bisect(lambda p: _binomial_cdf(successes - 1, trials, p), 1.0 - alpha / 2.0)
    )
    upper = (
        1.0
        if successes == trials
        else _bisect(lambda p: _binomial_cdf(successes, trials, p), alpha / 2.0)
    )
    return lower, upper


PAPER_PROTOCOL_SUCCESS = 0.92
"""Fig. 7 (§VI): the robot's success over 25 trials at 0.08 rad after training."""


def pooled_trials(rows: pd.DataFrame) -> dict[str, float]:
    """Evaluation rows' trials pooled: successes (success_rate x episodes, rounded), trials,
    their success rate and its Clopper-Pearson 95 % interval (``lower``, ``upper``)."""
    successes = int((rows["success_rate"] * rows["episodes"]).round().sum())
    trials = int(rows["episodes"].sum())
    lower, upper = clopper_pearson(successes, trials)
    return {
        "successes": successes,
        "trials": trials,
        "success": successes / trials,
        "lower": lower,
        "upper": upper,
    }


def protocol_table(results: pd.DataFrame) -> pd.DataFrame:
    """F6: each seed's final evaluation (successes of its trials) and all seeds pooled,
    with Clopper-Pearson 95 % intervals, against :data:`PAPER_PROTOCOL_SUCCESS`.

    The verdict: the pooled interval holds 0.92, *reproduced*; lies below it, *not
    reproduced*; above it, *exceeded*.
    """
    evals = results[results["split"] == "eval"].sort_values(["run_dir", "episode"], kind="stable")
    finals = evals.groupby("seed").tail(1)
    groups = [(str(int(seed)), run) for seed, run in finals.groupby("seed")]
    if groups:
        groups.append(("pooled", finals))
    rows = []
    for seed, group in groups:
        trials = pooled_trials(group)
        if trials["upper"] < PAPER_PROTOCOL_SUCCESS:
            verdict_text = "not reproduced"
        elif trials["lower"] > PAPER_PROTOCOL_SUCCESS:
            verdict_text = "exceeded"
        else:
            verdict_text = "reproduced"
        rows.append(
            {
                "seed": seed,
                "successes": trials["successes"],
                "trials": trials["trials"],
                "success": trials["success"],
                "ci_low": trials["lower"],
                "ci_high": trials["upper"],
                "verdict": verdict_text,
            }
        )
    return pd.DataFrame(rows)
