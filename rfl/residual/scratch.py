"""``residual=scratch``: learning from scratch; in the policy's states its joint torques"""

from __future__ import annotations

from rfl.residual.base import EFFORT_REPLACE, ResidualCommand, ResidualMode
from rfl.residual.units import JOINT_TORQUE_UNITS


class Scratch(ResidualMode):
    """``residual=scratch``: learning from scratch; in the policy's states its joint torques
    replace the controller's output (the controller still finds contact and aligns).

    A zero action here is *not* the plain controller: it is a zero torque (on top of the
    robot's gravity compensation).
    """

    name = "scratch"
    equation = "a = a_rl (in the RL states)"

    @property
    def dim(self) -> int:
        return 7

    @property
    def units(self) -> list[str]:
        return JOINT_TORQUE_UNITS

    def split(self, action, command: ResidualCommand) -> None:
        command.clear()
        command.effort_mode = EFFORT_REPLACE
        command.d_tau[:] = self.scaled(action)
