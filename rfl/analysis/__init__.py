"""Results: statistics over seeds (:mod:`.stats`), collecting runs into one checked table
(:mod:`.results`) and the paper's figures (:mod:`.figures`, imported on demand: it needs
matplotlib)."""

from __future__ import annotations

from rfl.analysis.results import (
    Collected,
    Issue,
    ResultsError,
    check_results,
    collect,
    find_runs,
    load_curriculum,
    load_metrics,
    load_provenance,
    load_results,
)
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
