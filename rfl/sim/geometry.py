"""Small rotation helpers shared by the entities and the uncertainty sampler."""

from __future__ import annotations

import numpy as np


def look_at_xyaxes(position: np.ndarray, target: np.ndarray) -> list[float]:
    """MJCF ``xyaxes`` of a camera at ``position`` looking at ``target`` (same frame, m).

    MuJoCo cameras look along their -z axis with +y up in the image. The image's up
    direction is chosen as close to the frame's +z as possible.

    Returns:
        Six numbers: the camera's x axis then its y axis, in the parent frame.
    """
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    up = np.array([0.0, 0.0, 1.0])
    if abs(forward @ up) > 0.99:
        up = np.array([1.0, 0.0, 0.0])
    x_axis = np.cross(forward, up)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(x_axis, forward)
    return [*x_axis.tolist(), *y_axis.tolist()]


def quat_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation vector (axis * angle, rad), shape (4,)."""
    rotvec = np.asarray(rotvec, float)
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = rotvec / angle
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def rotvec_from_quat(quat: np.ndarray) -> np.ndarray:
    """Rotation vector (rad) of a unit quaternion (w, x, y, z), shape (3,)."""
    quat = np.asarray(quat, float)
    if quat[0] < 0:
        quat = -quat
    sin_half = float(np.linalg.norm(quat[1:]))
    if sin_half < 1e-12:
        return np.zeros(3)
    angle = 2.0 * np.arctan2(sin_half, quat[0])
    return quat[1:] / sin_half * angle
