"""Statistics over seeds, as pure functions of score arrays (rliable style).

Every function takes ``scores`` of shape ``(num_seeds,)`` or ``(num_seeds, num_conditions)``:
one row per seed (one independent run), one column per condition (an evaluation episode, a
task, an uncertainty setting, ...). Scores are unitless (success rates in [0, 1]) or carry
the unit of whatever was measured (m, rad); results keep that unit. Nothing here seeds a
global random state: the bootstrap takes a ``numpy.random.Generator``.

References:
    Agarwal et al., "Deep Reinforcement Learning at the Edge of the Statistical Precipice",
    NeurIPS 2021 (the ``rliable`` library): the interquartile mean and stratified bootstrap
    confidence intervals.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Aggregate = Callable[[FloatArray], "FloatArray | float"]
"""Maps scores ``(num_seeds,)`` or ``(num_seeds, num_conditions)`` to a scalar or an array."""

IQM_TRIM_FRACTION = 0.25
"""Fraction of the sorted scores cut from each end for the interquartile mean."""


def as_scores(scores: ArrayLike) -> FloatArray:
    """Validate and convert scores to a float array.

    Args:
        scores: shape ``(num_seeds,)`` or ``(num_seeds, num_conditions)``, finite.

    Returns:
        The same values as ``float64``, same shape.

    Raises:
        ValueError: if the array is not 1-D or 2-D, has no seeds, or holds NaN or inf.
    """
    arr = np.asarray(scores, dtype=np.float64)
    if arr.ndim not in (1, 2):
        raise ValueError(
            f"scores must have shape (num_seeds,) or (num_seeds, num_conditions), "
            f"got shape {arr.shape}"
        )
    if arr.shape[0] == 0:
        raise ValueError(f"scores must hold at least one seed, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("scores must be finite (align or drop missing evaluations first)")
    return arr


def mean_std(
    scores: ArrayLike, std_factor: float = 1.0, ddof: int = 0
) -> tuple[FloatArray, FloatArray]:
    """Mean over seeds and a scaled standard deviation: the paper's error bars.

    Args:
        scores: shape ``(num_seeds,)`` or ``(num_seeds, num_conditions)``.
        std_factor: multiplies the std; the paper draws 0.5 std (Fig. 3) and 0.25 std
            (Figs. 5 and 6).
        ddof: delta degrees of freedom of the std (0: population std, as ``np.std``).
            A single seed gives std 0 with ``ddof=0``.

    Returns:
        ``(mean, std_factor * std)``, each of shape ``()`` or ``(num_conditions,)``.
    """
    arr = as_scores(scores)
    if std_factor < 0:
        raise ValueError(f"std_factor must be >= 0, got {std_factor}")
    if arr.shape[0] <= ddof:
        raise ValueError(f"std with ddof={ddof} needs more than {ddof} seed(s), got {arr.shape[0]}")
    return arr.mean(axis=0), std_factor * arr.std(axis=0, ddof=ddof)


def interquartile_mean(scores: ArrayLike, axis: int | None = 0) -> FloatArray | float:
    """Interquartile mean (IQM): the 25 % trimmed mean of rliable.

    Sorts the values, drops ``floor(0.25 * n)`` from each end and averages the rest, as
    ``scipy.stats.trim_mean(scores, 0.25, axis)`` does. With fewer than 4 values nothing
    is dropped (the IQM is the mean).

    Args:
        scores: shape ``(num_seeds,)`` or ``(num_seeds, num_conditions)``.
        axis: 0 for one IQM per condition over seeds; ``None`` for one IQM over all
            ``num_seeds * num_conditions`` values (rliable's ``aggregate_iqm``).

    Returns:
        Shape ``(num_conditions,)`` for ``axis=0`` on 2-D scores, else a float.
    """
    arr = as_scores(scores)
    if axis is None:
        arr, axis = arr.reshape(-1), 0
    if axis != 0:
        raise ValueError(f"axis must be 0 (over seeds) or None (over all values), got {axis}")
    n = arr.shape[0]
    cut = int(IQM_TRIM_FRACTION * n)
    kept = np.sort(arr, axis=0)[cut : n - cut]
    result = kept.mean(axis=0)
    return float(result) if np.ndim(result) == 0 else result


def iqm_per_condition(scores: FloatArray) -> FloatArray | float:
    """IQM over seeds for each condition: ``(num_seeds, C) -> (C,)``, ``(num_seeds,) -> ()``."""
    return interquartile_mean(scores, axis=0)


def mean_per_condition(scores: FloatArray) -> FloatArray | float:
    """Mean over seeds for each condition: ``(num_seeds, C) -> (C,)``, ``(num_seeds,) -> ()``."""
    result = as_scores(scores).mean(axis=0)
    return float(result) if np.ndim(result) == 0 else result


def aggregate_iqm(scores: FloatArray) -> float:
    """One IQM over every value of ``(num_seeds, num_conditions)`` (rliable's aggregate)."""
    return float(interquartile_mean(scores, axis=None))


def aggregate_mean(scores: FloatArray) -> float:
    """Mean over conditions of the per-condition means (rliable's ``aggregate_mean``)."""
    return float(np.mean(as_scores(scores).mean(axis=0)))


@dataclass(frozen=True)
class ConfidenceInterval:
    """A point estimate and its bootstrap interval; arrays share the aggregate's shape."""

    point: FloatArray
    lower: FloatArray
    upper: FloatArray
    confidence: float


def _resample(arr: FloatArray, rng: np.random.Generator) -> FloatArray:
    """Draw seeds with replacement, independently for every condition (stratum).

    Args:
        arr: shape ``(num_seeds,)`` or ``(num_seeds, num_conditions)``.

    Returns:
        Same shape; column ``j`` holds ``num_seeds`` draws from column ``j`` only.
    """
    n = arr.shape[0]
    idx = rng.integers(0, n, size=arr.shape)
    return arr[idx] if arr.ndim == 1 else np.take_along_axis(arr, idx, axis=0)


def stratified_bootstrap_ci(
    scores: ArrayLike,
    aggregate: Aggregate = iqm_per_condition,
    *,
    rng: np.random.Generator,
    n_bootstrap: int = 2000,
    confidence: float = 0.95,
) -> ConfidenceInterval:
    """Percentile confidence interval of ``aggregate(scores)`` by stratified bootstrap.

    Each bootstrap sample redraws the ``num_seeds`` rows with replacement independently in
    every condition column (each condition is a stratum, as rliable's
    ``StratifiedBootstrap`` treats each task), applies ``aggregate`` and keeps the result.
    The interval spans the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles
    of those results. For a per-condition aggregate this gives each condition's ordinary
    bootstrap interval; for an aggregate over conditions (``aggregate_iqm``) it is the
    stratified one.

    Args:
        scores: shape ``(num_seeds,)`` or ``(num_seeds, num_conditions)``.
        aggregate: maps an array of the shape of ``scores`` to a float or an array, e.g.
            :func:`iqm_per_condition`, :func:`mean_per_condition`, :func:`aggregate_iqm`.
        rng: the only source of randomness.
        n_bootstrap: number of bootstrap samples.
        confidence: coverage of the interval, in (0, 1).

    Returns:
        The point estimate ``aggregate(scores)`` and the interval bounds, each of the
        aggregate's output shape.
    """
    arr = as_scores(scores)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    if n_bootstrap < 1:
        raise ValueError(f"n_bootstrap must be >= 1, got {n_bootstrap}")
    point = np.asarray(aggregate(arr), dtype=np.float64)
    samples = np.stack(
        [np.asarray(aggregate(_resample(arr, rng)), dtype=np.float64) for _ in range(n_bootstrap)]
    )
    alpha = 1.0 - confidence
    lower, upper = np.quantile(samples, [alpha / 2.0, 1.0 - alpha / 2.0], axis=0)
    return ConfidenceInterval(point=point, lower=lower, upper=upper, confidence=confidence)
