"""``residual=none``: the plain controller, f(q, dq, tau); the policy has no action."""

from __future__ import annotations

from rfl.residual.base import ResidualCommand, ResidualMode


class NoResidual(ResidualMode):
    """``residual=none``: the plain controller, f(q, dq, tau); the policy has no action."""

    name = "none"

    @property
    def dim(self) -> int:
        return 0

    @property
    def units(self) -> list[str]:
        return []

    def split(self, action, command: ResidualCommand) -> None:
        command.clear()
