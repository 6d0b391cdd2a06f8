"""Rotation helpers of the controller's model: quaternion, rotation matrix, rotation vector.

Rotation matrices (3, 3) map body-frame vectors to world-frame ones; quaternions are
(w, x, y, z); rotation vectors (3,) are axis * angle, rad. The jitted functions write into the
caller's arrays and allocate nothing.
"""

from __future__ import annotations

import math

import numba
import numpy as np


def quat_to_mat(quat: tuple[float, float, float, float]) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (w, x, y, z), normalised first (as MuJoCo does)."""
    w, x, y, z = np.asarray(quat, float) / np.linalg.norm(quat)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@numba.njit(cache=True)
def orientation_error(
    rot_desired: np.ndarray, rot_current: np.ndarray, out_err: np.ndarray
) -> None:
    """Rotation vector of ``rot_desired @ rot_current.T``, world frame, rad.

    ``out_err`` is the axis-angle vector (3,) of the world-frame rotation that takes
    ``rot_current`` (3, 3) to ``rot_desired`` (3, 3): ``rot_desired = exp([err]x) rot_current``.
    Exact down to zero angle (no acos); accurate up to well past pi/2, not robust near pi
    (where the axis is ill-conditioned).
    """
    # Only the trace and the skew part of R = Rd Rc^T are needed: R_ij = sum_k Rd_ik Rc_jk.
    r = rot_desired
    c = rot_current
    r00 = r[0, 0] * c[0, 0] + r[0, 1] * c[0, 1] + r[0, 2] * c[0, 2]
    r11 = r[1, 0] * c[1, 0] + r[1, 1] * c[1, 1] + r[1, 2] * c[1, 2]
    r22 = r[2, 0] * c[2, 0] + r[2, 1] * c[2, 1] + r[2, 2] * c[2, 2]
    r01 = r[0, 0] * c[1, 0] + r[0, 1] * c[1, 1] + r[0, 2] * c[1, 2]
    r10 = r[1, 0] * c[0, 0] + r[1, 1] * c[0, 1] + r[1, 2] * c[0, 2]
    r02 = r[0, 0] * c[2, 0] + r[0, 1] * c[2, 1] + r[0, 2] * c[2, 2]
    r20 = r[2, 0] * c[0, 0] + r[2, 1] * c[0, 1] + r[2, 2] * c[0, 2]
    r12 = r[1, 0] * c[2, 0] + r[1, 1] * c[2, 1] + r[1, 2] * c[2, 2]
    r21 = r[2, 0] * c[1, 0] + r[2, 1] * c[1, 1] + r[2, 2] * c[1, 2]
    vx = 0.5 * (r21 - r12)
    vy = 0.5 * (r02 - r20)
    vz = 0.5 * (r10 - r01)
    s = math.sqrt(vx * vx + vy * vy + vz * vz)  # sin(angle)
    cs = 0.5 * (r00 + r11 + r22 - 1.0)  # cos(angle)
    # k = angle / sin(angle); for tiny angles its series 1 + angle^2 / 6 + O(angle^4) is
    # exact to rounding, also at 0.
    tiny = s < 1e-6 and cs > 0.0
    k = 1.0 + s * s / 6.0 if tiny else math.atan2(s, cs) / max(s, 1e-300)
    out_err[0] = k * vx
    out_err[1] = k * vy
    out_err[2] = k * vz


@numba.njit(cache=True)
def rotvec_to_mat(v: np.ndarray, out_rot: np.ndarray) -> None:
    """Rotation matrix (3, 3) of the rotation vector v (3,), rad (Rodrigues)."""
    th = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    if th < 1e-12:
        a = 1.0
        b = 0.5
    else:
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / (th * th)
    x, y, z = v[0], v[1], v[2]
    out_rot[0, 0] = 1.0 - b * (y * y + z * z)
    out_rot[0, 1] = -a * z + b * x * y
    out_rot[0, 2] = a * y + b * x * z
    out_rot[1, 0] = a * z + b * x * y
    out_rot[1, 1] = 1.0 - b * (x * x + z * z)
    out_rot[1, 2] = -a * x + b * y * z
    out_rot[2, 0] = -a * y + b * x * z
    out_rot[2, 1] = a * x + b * y * z
    out_rot[2, 2] = 1.0 - b * (x * x + y * y)
