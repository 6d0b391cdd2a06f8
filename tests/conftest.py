"""Shared fixtures: composed configs and built environments."""

from __future__ import annotations

import pytest

import rfl  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from rfl.config import compose_config


@pytest.fixture
def make_cfg():
    """Compose ``conf/config.yaml`` with overrides."""
    return lambda *overrides: compose_config(list(overrides))
