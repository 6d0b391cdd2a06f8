"""The residual-mode interface (paper §IV; docs/residual.md).

A residual mode maps the policy's action ``a`` in [-1, 1]^d (scaled per dimension, with
units) to what the 1 kHz kernel adds around the black-box controller ``f``:

- a *feedback* residual, added to what the controller reads: a joint-position offset
  ``d_q`` (7,) rad, or a tcp pose offset ``d_pose`` (6,) = (m, rotation vector rad) that
  the kernel turns into joint angles by IK at every physics step;
- an *effort* residual, added to what the controller outputs: joint torques ``d_tau``
  (7,) Nm, or a tcp wrench ``d_wrench`` (6,) N and Nm that the kernel maps through J^T at
  every physics step; or, for learning from scratch, torques that replace ``f``'s.

Outputs are bounded by construction: the action is clipped to [-1, 1] before scaling, and
the kernel clips the final torque to the Franka's limits. A zero action reproduces the
plain controller bit-for-bit (tested).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from dm_env import specs

from rfl.errors import RflError

FEEDBACK_NONE = 0
FEEDBACK_JOINT = 1
FEEDBACK_POSE = 2

EFFORT_NONE = 0
EFFORT_JOINT = 1
EFFORT_WRENCH = 2
EFFORT_REPLACE = 3


class NonFiniteActionError(RflError, ValueError):
    """The policy produced NaN or inf; the episode ends as a failure."""


@dataclass
class ResidualCommand:
    """What the kernel applies during one control period (all zero: the plain controller).

    Attributes:
        feedback_mode, effort_mode: the ``FEEDBACK_*`` and ``EFFORT_*`` codes.
        d_q: joint-position feedback offset (7,), rad.
        d_pose: tcp pose feedback offset (6,): position m, rotation vector rad, world frame.
        d_tau: joint torques (7,), Nm (added, or replacing f's for EFFORT_REPLACE).
        d_wrench: tcp wrench (6,): N, Nm, world frame, mapped by J^T at the measured q.
    """

    feedback_mode: int = FEEDBACK_NONE
    effort_mode: int = EFFORT_NONE
    d_q: np.ndarray = field(default_factory=lambda: np.zeros(7))
    d_pose: np.ndarray = field(default_factory=lambda: np.zeros(6))
    d_tau: np.ndarray = field(default_factory=lambda: np.zeros(7))
    d_wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def clear(self) -> None:
        """Back to the plain controller."""
        self.feedback_mode = FEEDBACK_NONE
        self.effort_mode = EFFORT_NONE
        self.d_q[:] = 0.0
        self.d_pose[:] = 0.0
        self.d_tau[:] = 0.0
        self.d_wrench[:] = 0.0


class ResidualMode(ABC):
    """One way of combining a policy with the controller.

    Args:
        scale: per-dimension scale of the action, shape (dim,), in :attr:`units`.
    """

    name: str = ""

    def __init__(self, scale: list[float] | np.ndarray) -> None:
        scale = np.asarray(scale, float)
        if scale.shape != (self.dim,):
            raise ValueError(
                f"residual '{self.name}': scale must have {self.dim} entries, "
                f"got {scale.shape[0] if scale.ndim else 'a scalar'}"
            )
        if np.any(scale < 0) or not np.all(np.isfinite(scale)):
            raise ValueError(f"residual '{self.name}': scale must be finite and >= 0")
        self.scale = scale
        # Built once: the composer asks for it at every control step.
        self._action_spec = specs.BoundedArray(
            (self.dim,), np.float64, -np.ones(self.dim), np.ones(self.dim), name=self.name
        )

    @property
    @abstractmethod
    def dim(self) -> int:
        """Size of the policy's action."""

    @property
    @abstractmethod
    def units(self) -> list[str]:
        """Unit of each action dimension after scaling."""

    def action_spec(self) -> specs.BoundedArray:
        """[-1, 1]^dim (the scale maps it to physical units)."""
        return self._action_spec

    def scaled(self, action: np.ndarray) -> np.ndarray:
        """``clip(action, -1, 1) * scale``; raises :class:`NonFiniteActionError` on NaN/inf."""
        action = np.asarray(action, float).reshape(-1)
        if action.shape != (self.dim,):
            raise ValueError(
                f"residual '{self.name}' expects {self.dim} actions, got {action.shape[0]}"
            )
        if not np.all(np.isfinite(action)):
            raise NonFiniteActionError(f"non-finite action {action}")
        return np.clip(action, -1.0, 1.0) * self.scale

    @abstractmethod
    def split(self, action: np.ndarray, command: ResidualCommand) -> None:
        """Write the residual for ``action`` (dim,) into ``command``."""
