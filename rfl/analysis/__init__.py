"""Results: the layout of a sweep on disk (:mod:`.schema`), reading it (:mod:`.loading`),
checking it (:mod:`.checks`) and collecting it into one table (:mod:`.collection`),
statistics over seeds (:mod:`.stats`), the numbers the figures draw (:mod:`.summaries`),
Table I (:mod:`.table1`) and the paper's figures (:mod:`.figures`, imported on demand: it
needs matplotlib)."""

from __future__ import annotations

from rfl.analysis.checks import Issue, check_results
from rfl.analysis.collection import Collected, collect
from rfl.analysis.loading import (
    find_runs,
    load_curriculum,
    load_metrics,
    load_provenance,
    load_results,
)
from rfl.analysis.schema import ResultsError
from rfl.analysis.stats import (
    ConfidenceInterval,
    interquartile_mean,
    mean_std,
    stratified_bootstrap_ci,
)

__all__ = [
    "Collected",
    "ConfidenceInterval",
    "Issue",
    "ResultsError",
    "check_results",
    "collect",
    "find_runs",
    "interquartile_mean",
    "load_curriculum",
    "load_metrics",
    "load_provenance",
    "load_results",
    "mean_std",
    "stratified_bootstrap_ci",
]
