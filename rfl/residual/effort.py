"""``residual=effort`` (RPL, Eq. 1): f(q, dq, tau) + a_tau, a_tau joint torques."""

from __future__ import annotations

from rfl.residual.base import EFFORT_JOINT, ResidualCommand, ResidualMode
from rfl.residual.units import JOINT_TORQUE_UNITS


class JointEffort(ResidualMode):
    """``residual=effort`` (RPL, Eq. 1): f(q, dq, tau) + a_tau, a_tau joint torques."""

    name = "effort"
    equation = "Eq. (1): a = f(o1) + a_rl"

    @property
    def dim(self) -> int:
        return 7

    @property
    def units(self) -> list[str]:
        return JOINT_TORQUE_UNITS

    def split(self, action, command: ResidualCommand) -> None:
        command.clear()
        command.effort_mode = EFFORT_JOINT
        command.d_tau[:] = self.scaled(action)
