"""``residual=hybrid`` (HRRL, Eq. 5): f(q + dq_res, dq, tau) + a_tau."""

from __future__ import annotations

from rfl.residual.base import EFFORT_JOINT, FEEDBACK_JOINT, ResidualCommand, ResidualMode
from rfl.residual.units import JOINT_ANGLE_UNITS, JOINT_TORQUE_UNITS


class JointSpaceHybrid(ResidualMode):
    """``residual=hybrid`` (HRRL, Eq. 5): f(q + dq_res, dq, tau) + a_tau.

    The action is 14-D: the first 7 are joint torques (Nm), the last 7 joint-position
    feedback offsets (rad), as in the paper.
    """

    name = "hybrid"

    @property
    def dim(self) -> int:
        return 14

    @property
    def units(self) -> list[str]:
        return JOINT_TORQUE_UNITS + JOINT_ANGLE_UNITS

    def split(self, action, command: ResidualCommand) -> None:
        command.clear()
        scaled = self.scaled(action)
        command.effort_mode = EFFORT_JOINT
        command.feedback_mode = FEEDBACK_JOINT
        command.d_tau[:] = scaled[:7]
        command.d_q[:] = scaled[7:]
