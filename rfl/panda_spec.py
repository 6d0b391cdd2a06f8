"""The Franka Emika Panda's fixed numbers, shared by the simulator and the controller.

A leaf module: it imports nothing from rfl, so both :mod:`rfl.sim` (which builds the robot)
and :mod:`rfl.control` (whose black-box controller has its own model of it) read the same
values from here without depending on each other.

Limits: Franka's datasheet (DESIGN notes: joint torques 87/87/87/87/12/12/12 Nm, joint
velocities 2.175 (1-4) and 2.61 (5-7) rad/s, torque rate 1000 Nm/s). Arrays are (7,),
base joint first.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

N_JOINTS = 7

PANDA_MJCF_PATH = Path(__file__).resolve().parent / "sim" / "assets" / "panda.xml"
"""The arm's MJCF that the simulator loads (a data file, read here without importing rfl.sim)."""

TORQUE_LIMITS_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
"""Joint torque limits (7,), Nm."""
VELOCITY_LIMITS_RAD_S = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
"""Joint velocity limits (7,), rad/s."""
TORQUE_RATE_LIMIT_NM_S = 1000.0
"""Joint torque rate limit, Nm/s (every joint)."""
JOINT_LOWER_RAD = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
"""Joint lower limits (7,), rad (the ``range`` of each joint in the MJCF)."""
JOINT_UPPER_RAD = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
"""Joint upper limits (7,), rad."""

TCP_QUAT_IN_FLANGE = (math.cos(-math.pi / 8), 0.0, 0.0, math.sin(-math.pi / 8))
"""Rotation of the tcp frame in the flange frame: -45 deg about z (w, x, y, z), like
Franka's default end-effector frame."""
