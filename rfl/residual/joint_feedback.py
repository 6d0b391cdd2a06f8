"""``residual=joint_feedback`` (RFL, Eq. 3): f(q + dq_res, dq, tau)."""

from __future__ import annotations

from rfl.residual.base import FEEDBACK_JOINT, ResidualCommand, ResidualMode
from rfl.residual.units import JOINT_ANGLE_UNITS


class JointPositionFeedback(ResidualMode):
    """``residual=joint_feedback`` (RFL, Eq. 3): f(q + dq_res, dq, tau)."""

    name = "joint_feedback"

    @property
    def dim(self) -> int:
        return 7

    @property
    def units(self) -> list[str]:
        return JOINT_ANGLE_UNITS

    def split(self, action, command: ResidualCommand) -> None:
        command.clear()
        command.feedback_mode = FEEDBACK_JOINT
        command.d_q[:] = self.scaled(action)
