"""``residual=wrench`` (Eq. 2): f(q, dq, tau) + J(q)^T w, w a tcp wrench (world frame)."""

from __future__ import annotations

from rfl.residual.base import EFFORT_WRENCH, ResidualCommand, ResidualMode
from rfl.residual.units import WRENCH_UNITS


class EndEffectorWrench(ResidualMode):
    """``residual=wrench`` (Eq. 2): f(q, dq, tau) + J(q)^T w, w a tcp wrench (world frame)."""

    name = "wrench"

    @property
    def dim(self) -> int:
        return 6

    @property
    def units(self) -> list[str]:
        return WRENCH_UNITS

    def split(self, action, command: ResidualCommand) -> None:
        command.clear()
        command.effort_mode = EFFORT_WRENCH
        command.d_wrench[:] = self.scaled(action)
