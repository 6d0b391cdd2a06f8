"""Units of the residual actions after scaling, per dimension."""

from __future__ import annotations

JOINT_TORQUE_UNITS = ["Nm"] * 7
JOINT_ANGLE_UNITS = ["rad"] * 7
WRENCH_UNITS = ["N"] * 3 + ["Nm"] * 3
POSE_UNITS = ["m"] * 3 + ["rad"] * 3
