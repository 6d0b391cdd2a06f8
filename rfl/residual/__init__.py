"""The residual modes (paper §IV), one module each, behind :class:`ResidualMode`."""

from __future__ import annotations

from rfl.residual.base import NonFiniteActionError, ResidualCommand, ResidualMode
from rfl.residual.effort import JointEffort
from rfl.residual.hybrid import JointSpaceHybrid
from rfl.residual.joint_feedback import JointPositionFeedback
from rfl.residual.none import NoResidual
from rfl.residual.pose_feedback import EndEffectorPoseFeedback
from rfl.residual.scratch import Scratch
from rfl.residual.wrench import EndEffectorWrench

MODES: dict[str, type[ResidualMode]] = {
    cls.name: cls
    for cls in (
        NoResidual,
        JointEffort,
        EndEffectorWrench,
        JointPositionFeedback,
        EndEffectorPoseFeedback,
        JointSpaceHybrid,
        Scratch,
    )
}
"""Residual modes by their config name (``residual.name``)."""


def make_residual(name: str, scale: list[float]) -> ResidualMode:
    """The residual mode ``name`` with per-dimension ``scale``."""
    try:
        cls = MODES[name]
    except KeyError:
        raise ValueError(f"unknown residual '{name}'; modes: {sorted(MODES)}") from None
    return cls(scale)


__all__ = ["MODES", "NonFiniteActionError", "ResidualCommand", "ResidualMode", "make_residual"]
