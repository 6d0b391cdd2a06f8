"""The analysis tests' synthetic sweep (a module may define its own ``sweep``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.analysis.fake_sweep import make_sweep


@pytest.fixture
def sweep(tmp_path: Path) -> Path:
    """A finished, clean synthetic sweep, fresh per test."""
    return make_sweep(tmp_path / "sweep")
