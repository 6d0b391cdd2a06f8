"""Hole-pose uncertainty: each episode's hole pose ~ Gaussian around the nominal pose.

Position: the offset (dx, dy) in the horizontal plane, each ~ N(0, pos_std) in m.
Orientation: a tilt about the horizontal axes, the rotation vector (rx, ry, 0) with
rx, ry ~ N(0, ori_std) in rad, applied about the centre of the bore's upper face (the
fixture's frame origin), so the pivot does not move with the tilt (paper §V-A).

The nominal pose is what the controller knows; the sampled pose is hidden from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rfl.sim.geometry import quat_from_rotvec


@dataclass(frozen=True)
class HolePose:
    """One episode's hole pose in the world frame.

    Attributes:
        pos_m: centre of the bore's upper face, shape (3,), m.
        quat: orientation (w, x, y, z), shape (4,).
        offset_m: (dx, dy) from the nominal position, shape (2,), m.
        tilt_rad: (rx, ry) rotation vector components about world x and y, shape (2,), rad.
    """

    pos_m: np.ndarray
    quat: np.ndarray
    offset_m: np.ndarray
    tilt_rad: np.ndarray


def sample_hole_pose(
    nominal_pos_m: np.ndarray,
    pos_std_m: float,
    ori_std_rad: float,
    random_state: np.random.RandomState,
) -> HolePose:
    """Sample a hole pose around ``nominal_pos_m`` (the nominal orientation is upright).

    Args:
        nominal_pos_m: nominal centre of the bore's upper face, shape (3,), m.
        pos_std_m: std of each horizontal position component, m (>= 0).
        ori_std_rad: std of each tilt component, rad (>= 0).
        random_state: the episode's random state; the only source of randomness.

    Raises:
        ValueError: a negative or non-finite std.
    """
    for name, value in (("pos_std_m", pos_std_m), ("ori_std_rad", ori_std_rad)):
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    # Always draw both, so a std of 0 in one axis does not change the other's samples.
    offset = random_state.normal(0.0, 1.0, size=2) * pos_std_m
    tilt = random_state.normal(0.0, 1.0, size=2) * ori_std_rad
    pos = np.asarray(nominal_pos_m, float) + np.array([offset[0], offset[1], 0.0])
    quat = quat_from_rotvec(np.array([tilt[0], tilt[1], 0.0]))
    return HolePose(pos_m=pos, quat=quat, offset_m=offset, tilt_rad=tilt)
