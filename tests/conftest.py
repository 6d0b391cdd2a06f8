"""Shared fixtures: composed configs and built environments; the slurm tests' summary line.

The summary's hooks are here, not in ``tests/cluster/conftest.py``: with pytest-xdist only
this conftest is loaded in the controller process, which prints the terminal summary.
"""

from __future__ import annotations

from collections import Counter

import pytest

import rfl  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from rfl.config import compose_config


@pytest.fixture
def make_cfg():
    """Compose ``conf/config.yaml`` with overrides."""
    return lambda *overrides: compose_config(list(overrides))


_SLURM_TESTS: Counter[str] = Counter()  # outcomes of the slurm tests (pytest-xdist: all workers)
_SLURM_SECONDS: list[float] = []  # their setups (the cluster's start included), calls, teardowns


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Count the slurm tests' outcomes and time (setup, call and teardown)."""
    if "slurm" not in report.keywords:
        return
    _SLURM_SECONDS.append(report.duration)
    if report.when == "call" or (report.when == "setup" and not report.passed):
        _SLURM_TESTS[report.outcome] += 1


def pytest_terminal_summary(terminalreporter) -> None:
    """One line: how many slurm tests ran, were skipped or failed, and in how long."""
    if _SLURM_TESTS:
        counts = ", ".join(f"{n} {outcome}" for outcome, n in sorted(_SLURM_TESTS.items()))
        terminalreporter.write_line(
            f"slurm tests: {counts} in {sum(_SLURM_SECONDS):.0f} s "
            "(cluster: tests/cluster/slurm_local.sh)"
        )
