"""The numbers the figures draw, summarised over seeds: learning curves and curriculum histories.

:func:`summarize_curves` aligns the runs' evaluation curves (:func:`align_curves`) and gives
the mean with std error bars or the IQM with stratified bootstrap intervals
(:mod:`rfl.analysis.stats`), the final evaluation of each finished run apart
(:func:`final_evaluations`); :func:`summarize_curriculum` averages the training envs'
difficulty histories. :mod:`rfl.analysis.figures` only draws these frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pandas as pd

from rfl.analysis import stats
from rfl.analysis.schema import ResultsError


def episode_bins(episodes: np.ndarray, bin_episodes: int) -> np.ndarray:
    """Label episodes by bin: 0 stays 0 (zero-shot), ``e > 0`` goes to ``ceil(e / w) * w``.

    Args:
        episodes: shape ``(n,)``, training episodes at the evaluation points.
        bin_episodes: bin width ``w`` in episodes.

    Returns:
        Shape ``(n,)``, the right edge of each episode's bin.
    """
    if bin_episodes < 1:
        raise ValueError(f"bin_episodes must be >= 1, got {bin_episodes}")
    e = np.asarray(episodes, dtype=np.int64)
    return np.where(e <= 0, 0, -(-e // bin_episodes) * bin_episodes)


def _default_bin(rows: pd.DataFrame) -> int:
    """The widest median evaluation interval of any run: each run has a point in most bins."""
    widths = []
    for _, g in rows.groupby("run_dir"):
        eps = np.unique(g["episode"].to_numpy())
        if len(eps) > 1:
            widths.append(float(np.median(np.diff(eps))))
    return max(1, math.ceil(max(widths))) if widths else 1


def align_curves(
    rows: pd.DataFrame, value: str = "success_rate", bin_episodes: int | None = None
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Runs' curves as one matrix over a common episode axis.

    If every run evaluated at the same episodes, those episodes are the axis. Otherwise the
    episodes are binned with :func:`episode_bins` (width ``bin_episodes``, default the
    widest median evaluation interval of any run), a run's value in a bin is the mean of
    its points there, and only bins where every run has a value are kept (a run that
    stopped early shortens the axis rather than biasing the tail). Episode 0, the
    controller's zero-shot evaluation, is always its own bin.

    Args:
        rows: metrics rows of one group (e.g. one variant, uncertainty and split), with
            ``run_dir``, ``episode`` and ``value``.
        value: the column to align.
        bin_episodes: force binning with this width, even when the schedules agree.

    Returns:
        ``(episodes, scores, run_dirs)``: episodes of shape ``(E,)``, scores of shape
        ``(num_runs, E)`` without NaN, and the runs in row order.
    """
    table = rows.pivot_table(index="run_dir", columns="episode", values=value, aggfunc="mean")
    if bin_episodes is None and not table.isna().to_numpy().any():
        return table.columns.to_numpy(), table.to_numpy(dtype=np.float64), list(table.index)
    width = bin_episodes if bin_episodes is not None else _default_bin(rows)
    binned = rows.assign(_bin=episode_bins(rows["episode"].to_numpy(), width))
    table = binned.pivot_table(index="run_dir", columns="_bin", values=value, aggfunc="mean")
    table = table.dropna(axis=1, how="any")
    return table.columns.to_numpy(), table.to_numpy(dtype=np.float64), list(table.index)


CURVE_COLUMNS: tuple[str, ...] = (
    "uncertainty",
    "variant",
    "episode",
    "n_seeds",
    "center",
    "lower",
    "upper",
    "final",
)
"""Columns of :func:`summarize_curves`: ``center`` is the mean or IQM, ``lower``/``upper``
the error bar or interval bounds; ``final`` marks the final evaluation's point (a row of
its own, not a point of the curve: :func:`final_evaluations`)."""


def summarize_curves(
    metrics: pd.DataFrame,
    *,
    statistic: Literal["mean", "iqm"] = "mean",
    value: str = "success_rate",
    split: str = "eval",
    std_factor: float = 0.25,
    confidence: float = 0.95,
    n_bootstrap: int = 2000,
    rng: np.random.Generator | None = None,
    bin_episodes: int | None = None,
) -> pd.DataFrame:
    """Learning curves over seeds: one row per (uncertainty, variant, episode).

    Args:
        metrics: rows of :func:`rfl.analysis.loading.load_metrics`.
        statistic: ``"mean"``: center = mean over seeds, bounds = mean -/+ ``std_factor``
            std. ``"iqm"``: center = IQM, bounds = the ``confidence`` stratified bootstrap
            interval (``n_bootstrap`` samples drawn from ``rng``).
        value: the metric, e.g. ``success_rate``.
        split: ``"eval"`` (the constant evaluation difficulty) or ``"train"``.
        std_factor: error bar half-width in stds (``"mean"`` only).
        confidence, n_bootstrap, rng: bootstrap settings (``"iqm"`` only; ``rng`` required).
        bin_episodes: see :func:`align_curves`.

    Returns:
        Columns :data:`CURVE_COLUMNS`; a group with one seed has ``lower == upper == center``.
        The final evaluations of the finished runs (:func:`final_evaluations`) are
        summarised apart, in rows with ``final`` True.
    """
    rows = metrics[metrics["split"] == split]
    if rows.empty:
        raise ResultsError(
            f"no rows with split '{split}' (have {sorted(metrics['split'].unique())})"
        )
    if statistic == "iqm" and rng is None:
        raise ValueError("statistic 'iqm' needs an rng for the bootstrap")
    final = final_evaluations(rows) if split == "eval" else pd.Series(False, index=rows.index)
    frames = []
    for (unc, variant), g in rows.groupby(["uncertainty", "variant"], sort=False):
        for is_final in (False, True):
            part = g[final.loc[g.index] == is_final]
            if part.empty:
                continue
            episodes, scores, _ = align_curves(part, value, bin_episodes)
            n = scores.shape[0]
            if statistic == "mean":
                center, err = stats.mean_std(scores, std_factor=std_factor)
                lower, upper = center - err, center + err
            elif n == 1:
                center = lower = upper = scores[0]
            else:
                assert rng is not None
                ci = stats.stratified_bootstrap_ci(
                    scores,
                    stats.iqm_per_condition,
                    rng=rng,
                    n_bootstrap=n_bootstrap,
                    confidence=confidence,
                )
                center, lower, upper = ci.point, ci.lower, ci.upper
            frames.append(
                pd.DataFrame(
                    {
                        "uncertainty": unc,
                        "variant": variant,
                        "episode": episodes,
                        "n_seeds": n,
                        "center": center,
                        "lower": lower,
                        "upper": upper,
                        "final": is_final,
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)[list(CURVE_COLUMNS)]


def final_evaluations(rows: pd.DataFrame) -> pd.Series:
    """Which evaluation rows are a run's final evaluation (``scale.final_eval_episodes``
    episodes of the final policy, rfl/learn/trainer.py): the last evaluation row of each
    finished run (``finished``; all False without that column).

    Args:
        rows: evaluation rows of :func:`rfl.analysis.loading.load_metrics` (``run_dir``,
            ``finished``), in file order.

    Returns:
        A boolean Series on ``rows``' index.
    """
    if "finished" not in rows.columns or rows.empty:
        return pd.Series(False, index=rows.index)
    last = rows.groupby("run_dir", sort=False).cumcount(ascending=False) == 0
    return last & rows["finished"].astype(bool)


def _hold(episodes: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Sample a step function (value holds from its episode on) at ``grid``; before the first
    record the first value holds. Shapes ``(n,)``, ``(n,)``, ``(G,)`` -> ``(G,)``."""
    order = np.argsort(episodes, kind="stable")
    e, v = episodes[order], values[order]
    idx = np.searchsorted(e, grid, side="right") - 1
    return v[np.clip(idx, 0, len(v) - 1)]


MAX_CURRICULUM_POINTS = 500
"""At most this many grid episodes per curriculum history (longer histories are resampled)."""


def summarize_curriculum(
    curriculum: pd.DataFrame, *, std_factor: float = 0.25, quantities: Sequence[str] = ()
) -> pd.DataFrame:
    """Curriculum difficulty over training: mean and band over seeds and training envs.

    Each (run, env) history is a step function of the episode (a difficulty holds until the
    env's next update). Per (uncertainty, variant) the histories are sampled on the union of
    their update episodes, up to the last episode every run reached, and averaged.

    A curriculum row counts its own environment's episodes; every training round runs one
    episode in each training environment (rfl/learn/trainer.py), so its environment's
    episode ``e`` is the run's training episode ``e x n_envs`` (``n_envs``: the run's
    training environments). The returned ``episode`` is that run-level count, the x axis
    of the learning curves.

    Args:
        curriculum: rows of :func:`rfl.analysis.loading.load_curriculum`.
        std_factor: band half-width in stds (the paper's Fig. 6: 0.25).
        quantities: columns to summarise; default ``pos_std`` and ``ori_std``.

    Returns:
        Columns ``uncertainty, variant, quantity, episode, n_seeds, n_histories, center,
        lower, upper`` (stds in m for ``pos_std``, rad for ``ori_std``).
    """
    if curriculum.empty:
        raise ResultsError("the curriculum table is empty: no run wrote curriculum.csv")
    quantities = list(quantities) or ["pos_std", "ori_std"]
    n_envs = curriculum.groupby("run_dir")["env_id"].transform("nunique")
    curriculum = curriculum.assign(episode=curriculum["episode"] * n_envs)
    frames = []
    for (unc, variant), g in curriculum.groupby(["uncertainty", "variant"], sort=False):
        last = g.groupby("run_dir")["episode"].max().min()
        grid = np.unique(g.loc[g["episode"] <= last, "episode"].to_numpy())
        if len(grid) > MAX_CURRICULUM_POINTS:
            grid = np.unique(np.linspace(grid[0], grid[-1], MAX_CURRICULUM_POINTS).round())
        histories = list(g.groupby(["run_dir", "env_id"]))
        for q in quantities:
            samples = np.stack(
                [_hold(h["episode"].to_numpy(), h[q].to_numpy(float), grid) for _, h in histories]
            )
            center, err = stats.mean_std(samples, std_factor=std_factor)
            frames.append(
                pd.DataFrame(
                    {
                        "uncertainty": unc,
                        "variant": variant,
                        "quantity": q,
                        "episode": grid,
                        "n_seeds": g["run_dir"].nunique(),
                        "n_histories": len(histories),
                        "center": center,
                        "lower": center - err,
                        "upper": center + err,
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)
