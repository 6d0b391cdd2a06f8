"""``residual=pose_feedback`` (Eq. 4): f(IK(FK(q) + dx), dq, tau)."""

from __future__ import annotations

from rfl.residual.base import FEEDBACK_POSE, ResidualCommand, ResidualMode
from rfl.residual.units import POSE_UNITS


class EndEffectorPoseFeedback(ResidualMode):
    """``residual=pose_feedback`` (Eq. 4): f(IK(FK(q) + dx), dq, tau).

    Parametrisation of dx (6,): a tcp position offset (m) and a rotation vector (rad), both
    in the world frame; the pose the controller believes is (p + dx_p, exp([dx_r]) R).
    The kernel solves the IK by damped least squares, warm-started at the measured q, at
    every physics step.
    """

    name = "pose_feedback"

    @property
    def dim(self) -> int:
        return 6

    @property
    def units(self) -> list[str]:
        return POSE_UNITS

    def split(self, action, command: ResidualCommand) -> None:
        command.clear()
        command.feedback_mode = FEEDBACK_POSE
        command.d_pose[:] = self.scaled(action)
