"""``residual=scratch``: learning from scratch; in the policy's states its joint torques
replace the controller's output."""

from __future__ import annotations

from rfl.residual.base import EFFORT_REPLACE
from rfl.residual.effort import JointEffort


class Scratch(JointEffort):
    """``residual=scratch``: learning from scratch; in the policy's states its joint torques
    (7,) Nm replace the controller's output (the controller still finds contact and aligns).

    The same action as :class:`~rfl.residual.effort.JointEffort`, applied instead of f's
    torques. A zero action here is *not* the plain controller: it is a zero torque (on top
    of the robot's gravity compensation).
    """

    name = "scratch"
    effort_code = EFFORT_REPLACE
