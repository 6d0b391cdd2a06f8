"""``residual=effort`` (RPL, Eq. 1): f(q, dq, tau) + a_tau, a_tau joint torques."""

from __future__ import annotations

from rfl.residual.base import EFFORT_JOINT, ResidualCommand, ResidualMode
from rfl.residual.units import JOINT_TORQUE_UNITS


class JointEffort(ResidualMode):
    """``residual=effort`` (RPL, Eq. 1): f(q, dq, tau) + a_tau, a_tau joint torques (7,) Nm."""

    name = "effort"
    effort_code = EFFORT_JOINT
    """How the kernel applies the torques (an ``EFFORT_*`` code): added to f's output."""

    @property
    def dim(self) -> int:
        return 7

    @property
    def units(self) -> list[str]:
        return JOINT_TORQUE_UNITS

    def split(self, action, command: ResidualCommand) -> None:
        command.clear()
        command.effort_mode = self.effort_code
        command.d_tau[:] = self.scaled(action)
