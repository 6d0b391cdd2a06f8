"""What a sweep looks like on disk: the files of a run directory and the columns of its tables.

A sweep directory holds run directories at any depth; a run directory is one that contains
``metrics.csv`` (see :data:`METRIC_COLUMNS`), with ``curriculum.csv``, ``provenance.json``,
``config.yaml`` and, once finished, a ``DONE`` marker beside it. A sweep launcher also
leaves ``sweep_plan.json`` at the top.

:class:`ResultsError` is the one error of :mod:`rfl.analysis`: a file that does not fit this
schema, or a sweep whose runs cannot be collected (:mod:`rfl.analysis.checks`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from rfl.curriculum.curriculum import HISTORY_COLUMNS
from rfl.errors import RflError

if TYPE_CHECKING:
    from rfl.analysis.checks import Issue

METRICS_FILE = "metrics.csv"
CURRICULUM_FILE = "curriculum.csv"
PROVENANCE_FILE = "provenance.json"
DONE_FILE = "DONE"

PLAN_FILE = "sweep_plan.json"
"""Written by the sweep launchers (:func:`rfl.sweep.jobs.write_plan`): every planned run."""

METRIC_COLUMNS: tuple[str, ...] = (
    "run_id",
    "seed",
    "config_hash",
    "variant",
    "uncertainty",
    "episode",
    "learning_steps",
    "env_steps",
    "split",
    "success_rate",
    "pos_std",
    "ori_std",
    "wall_s",
)
"""Columns of a run's ``metrics.csv``: one row per evaluation point (stds in m and rad)."""

CURRICULUM_COLUMNS: tuple[str, ...] = HISTORY_COLUMNS
"""Columns of a run's ``curriculum.csv``: one row per curriculum update of a training env
(the rows of :meth:`rfl.curriculum.Curriculum.history_rows`)."""

IDENTITY_COLUMNS: tuple[str, ...] = ("run_id", "seed", "config_hash", "variant", "uncertainty")
"""Columns constant within one run."""

STRING_COLUMNS: dict[str, type] = {
    "run_id": str,
    "config_hash": str,
    "variant": str,
    "uncertainty": str,
    "split": str,
    "run_dir": str,
}
"""Read as strings even when they look like numbers (a hex hash of digits only)."""

NUMERIC_COLUMNS: tuple[str, ...] = (
    "seed",
    "episode",
    "learning_steps",
    "env_steps",
    "success_rate",
    "pos_std",
    "ori_std",
    "wall_s",
)
"""Columns of :data:`METRIC_COLUMNS` that hold a number in every row."""

UNCERTAINTY_ORDER: tuple[str, ...] = ("position", "orientation", "both")
"""The paper's order of the uncertainty settings (Table I, Fig. 5)."""


def uncertainty_order(values: Iterable[str]) -> list[str]:
    """Uncertainty names in the paper's order (position, orientation, both), others after."""
    present = set(values)
    known = [u for u in UNCERTAINTY_ORDER if u in present]
    return known + sorted(present - set(known))


class ResultsError(RflError):
    """The runs of a sweep cannot be collected as they are; the message names each problem.

    Attributes:
        issues: the problems that were not allowed (empty for a missing or malformed file).
        summary: :func:`rfl.analysis.checks.describe` of the runs that were found ("" if none
            could be read).
    """

    def __init__(self, message: str, issues: Sequence[Issue] = (), summary: str = "") -> None:
        self.issues = list(issues)
        self.summary = summary
        if self.issues:
            lines = "\n".join(f"  - {issue}" for issue in self.issues)
            message = f"{message}: {len(self.issues)} problem(s):\n{lines}"
        super().__init__(message)
