"""The set-point that the state machine hands the controller at 40 Hz."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SetPoint:
    """A Cartesian impedance set-point for the tcp, in the robot's base (world) frame.

    Attributes:
        pos_m: desired tcp position, shape (3,), m.
        rot: desired tcp orientation, rotation matrix, shape (3, 3).
        stiffness: per-axis stiffness, shape (6,): N/m for x, y, z and Nm/rad for the three
            rotations (world axes).
        wrench: feed-forward wrench at the tcp, shape (6,): N then Nm, world frame.
        damping: per-axis damping, shape (6,), N s/m and Nm s/rad; ``None`` lets the
            controller choose critical damping for the stiffness.
    """

    pos_m: np.ndarray
    rot: np.ndarray
    stiffness: np.ndarray
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    damping: np.ndarray | None = None
