"""Range checks of config values, raising :class:`rfl.errors.ConfigError` naming the key.

A leaf module: the schemas that are also runtime parameter objects (the controller's, the
state machine's, PPO's) check their own fields with these in ``__post_init__``, and
:func:`rfl.config.validate` checks the other groups with them, so every check is written
once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from rfl.errors import ConfigError

MAX_STIFFNESS = [1.0e4] * 3 + [1.0e3] * 3
"""Largest Cartesian stiffness, N/m and Nm/rad: libfranka's default is 3000 N/m and
300 Nm/rad; at 1e4 N/m Table I's 1.5 cm error already asks for 150 N, about what the
87 Nm joints give at the tcp, and at 1e3 Nm/rad a 0.012 rad tilt asks for the 12 Nm of the
wrist joints: a stiffer law only saturates the torque limits."""


def check_positive(key: str, value: Any) -> float:
    """``value`` as a float if it is a finite number > 0; else raise naming ``key``."""
    if value is None or not math.isfinite(value) or value <= 0:
        raise ConfigError(key, f"must be a positive finite number, got {value!r}")
    return float(value)


def check_sizes(sizes: dict[str, Any]) -> None:
    """Raise naming the first key of ``sizes`` (config key -> value) whose value is not a
    positive integer (a layer width, an observation or action size)."""
    for key, value in sizes.items():
        if not isinstance(value, int) or value <= 0:
            raise ConfigError(key, f"must be a positive integer, got {value!r}")


def check_nonnegative(key: str, value: Any) -> None:
    """Raise naming ``key`` unless ``value`` is a finite number >= 0."""
    if not math.isfinite(value) or value < 0:
        raise ConfigError(key, f"must be a finite number >= 0, got {value}")


def check_vector(key: str, value: Any, size: int, minimum: float = 0.0) -> None:
    """Raise naming ``key`` unless ``value`` is ``size`` finite numbers >= ``minimum``."""
    if value is None or len(value) != size:
        raise ConfigError(key, f"must be a list of {size} numbers, got {value!r}")
    for item in value:
        if not math.isfinite(item) or item < minimum:
            raise ConfigError(key, f"every entry must be a finite number >= {minimum}, got {item}")


def check_stiffness(key: str, values: Sequence[float], first_axis: int = 0) -> None:
    """Entries of a Cartesian stiffness (axes from ``first_axis``: 0-2 N/m, 3-5 Nm/rad)
    within :data:`MAX_STIFFNESS`; raise naming ``key`` otherwise."""
    for i, value in enumerate(list(values)[: 6 - first_axis]):
        bound = MAX_STIFFNESS[first_axis + i]
        if not value <= bound:
            unit = "N/m" if first_axis + i < 3 else "Nm/rad"
            raise ConfigError(
                key,
                f"entry {first_axis + i} is {value:g} {unit}: must be <= {bound:g} {unit} "
                "(stiffer only saturates the robot's torque limits)",
            )
