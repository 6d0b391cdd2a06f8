"""The controller's own kinematic model of the Panda: FK, Jacobian and IK at the peg's tcp.

The controller is a black box that never reads the simulator's state: everything here is
computed from the joint angles ``q`` alone, with pure numpy/numba and no MuJoCo call.

Frames and units:

- *world* is the robot base frame (``link0``); the simulated world puts it at the world
  origin with identity orientation, so the two coincide.
- The chain is that of ``rfl/sim/assets/panda.xml`` (Franka's modified-DH parameters written
  as body offsets), read from that file by :mod:`rfl.panda_spec` at import: seven hinges,
  each about its body's local z, then the flange 0.107 m along link 7's z, then the tcp
  ``tcp_offset_m`` (the peg length, m) along the flange's z, rotated by
  :data:`rfl.panda_spec.TCP_QUAT_IN_FLANGE` (-45 deg about z).
- Lengths in m, angles in rad, rotation matrices map tcp-frame vectors to world-frame ones.

The hot-path functions (:func:`fk_tcp`, :func:`jacobian_tcp`, :func:`fk_jacobian_tcp`,
:func:`orientation_error`, :func:`ik_dls_ws`) are ``numba.njit(cache=True)``, write into the
caller's arrays and allocate nothing; :func:`ik_dls` allocates one small scratch buffer per
call (use :func:`ik_dls_ws` with a buffer of :data:`IK_WORK_SIZE` floats in a 1 kHz loop).
All arrays are float64 and C-contiguous. :class:`PandaKinematics` wraps them for non-hot code.
Their timings are :mod:`rfl.benchmarks.kinematics` (``python -m rfl.bench --only control``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rfl import panda_spec
from rfl.control import rotations
from rfl.control.jit_cache import recompile_if_stale, source_crc
from rfl.control.rotations import orientation_error, quat_to_mat, rotvec_to_mat
from rfl.errors import RflError
from rfl.panda_spec import DEFAULT_TCP_OFFSET_M, FLANGE_OFFSET_M, TCP_QUAT_IN_FLANGE

__all__ = [
    "DEFAULT_TCP_OFFSET_M",
    "FLANGE_OFFSET_M",
    "IK_DAMPING_DEFAULT",
    "IK_MAX_ITERS_DEFAULT",
    "IK_TOL_POS_M_DEFAULT",
    "IK_TOL_ROT_RAD_DEFAULT",
    "IK_WORK_SIZE",
    "JOINT_LOWER_RAD",
    "JOINT_UPPER_RAD",
    "TCP_ROT_IN_FLANGE",
    "IKNotConvergedError",
    "PandaKinematics",
    "fk_jacobian_tcp",
    "fk_tcp",
    "ik_dls",
    "ik_dls_ws",
    "jacobian_tcp",
    "orientation_error",
    "rotvec_to_mat",
]

IK_DAMPING_DEFAULT = 1e-4
"""Default DLS damping ``lambda^2``, added to the diagonal of ``J J^T`` (mixed units: m^2 on
the position rows, rad^2 on the rotation rows). It shrinks each step by
``sigma^2 / (sigma^2 + lambda^2)``, i.e. < 1 % for the Panda's singular values (>= 0.1) away
from singularities, and bounds the step near them."""
IK_MAX_ITERS_DEFAULT = 10
IK_TOL_POS_M_DEFAULT = 1e-5
"""Default IK position tolerance: 10 um."""
IK_TOL_ROT_RAD_DEFAULT = 1e-4
"""Default IK orientation tolerance: 0.1 mrad."""

IK_WORK_SIZE = 102
"""Floats of scratch space that :func:`ik_dls_ws` needs: Jacobian 42, ``J J^T`` 36,
error 6, solve 6, tcp position 3, tcp rotation 9."""


# Read by the jitted code, which freezes them as compile-time constants (see _frozen_constants).
# Body offsets of link1..link7 in their parent, from the MJCF (rfl.panda_spec): position (m)
# and rotation (3, 3); each joint is a hinge about its body's local z, at the body's origin.
_LINK_POS_M = np.ascontiguousarray(panda_spec.LINK_POS_M, dtype=np.float64).copy()
_LINK_ROT = np.ascontiguousarray(np.stack([quat_to_mat(qt) for qt in panda_spec.LINK_QUAT]))

JOINT_LOWER_RAD = np.ascontiguousarray(panda_spec.JOINT_LOWER_RAD, dtype=np.float64).copy()
"""Franka joint lower limits (7,), rad (copied from :mod:`rfl.panda_spec`)."""
JOINT_UPPER_RAD = np.ascontiguousarray(panda_spec.JOINT_UPPER_RAD, dtype=np.float64).copy()
"""Franka joint upper limits (7,), rad (copied from :mod:`rfl.panda_spec`)."""
TCP_ROT_IN_FLANGE = quat_to_mat(TCP_QUAT_IN_FLANGE)
"""Rotation (3, 3) of the tcp frame in the flange frame: -45 deg about z."""


@numba.njit(cache=True)
def _chain(
    q: np.ndarray,
    tcp_offset_m: float,
    out_pos: np.ndarray,
    out_rot: np.ndarray,
    out_jac: np.ndarray,
    with_pose: bool,
    with_jac: bool,
) -> None:
    """Walk the chain once: if with_pose, the tcp pose into out_pos/out_rot; if with_jac,
    the Jacobian into out_jac. Arrays whose flag is off are not touched.

    While walking, out_jac[3:6, i] receives joint i's axis (world z of body i) and
    out_jac[0:3, i] the joint's anchor; the linear rows are completed at the end.
    """
    # Current body frame in world: rotation r** (row, column), origin p*.
    r00, r01, r02 = 1.0, 0.0, 0.0
    r10, r11, r12 = 0.0, 1.0, 0.0
    r20, r21, r22 = 0.0, 0.0, 1.0
    px, py, pz = 0.0, 0.0, 0.0
    for i in range(7):
        # Fixed offset of body i in its parent.
        lx, ly, lz = _LINK_POS_M[i, 0], _LINK_POS_M[i, 1], _LINK_POS_M[i, 2]
        px += r00 * lx + r01 * ly + r02 * lz
        py += r10 * lx + r11 * ly + r12 * lz
        pz += r20 * lx + r21 * ly + r22 * lz
        f = _LINK_ROT[i]
        a00 = r00 * f[0, 0] + r01 * f[1, 0] + r02 * f[2, 0]
        a01 = r00 * f[0, 1] + r01 * f[1, 1] + r02 * f[2, 1]
        a02 = r00 * f[0, 2] + r01 * f[1, 2] + r02 * f[2, 2]
        a10 = r10 * f[0, 0] + r11 * f[1, 0] + r12 * f[2, 0]
        a11 = r10 * f[0, 1] + r11 * f[1, 1] + r12 * f[2, 1]
        a12 = r10 * f[0, 2] + r11 * f[1, 2] + r12 * f[2, 2]
        a20 = r20 * f[0, 0] + r21 * f[1, 0] + r22 * f[2, 0]
        a21 = r20 * f[0, 1] + r21 * f[1, 1] + r22 * f[2, 1]
        a22 = r20 * f[0, 2] + r21 * f[1, 2] + r22 * f[2, 2]
        # Hinge about the local z: R <- R Rz(q_i); the z column is unchanged.
        c = math.cos(q[i])
        s = math.sin(q[i])
        r00 = c * a00 + s * a01
        r01 = c * a01 - s * a00
        r10 = c * a10 + s * a11
        r11 = c * a11 - s * a10
        r20 = c * a20 + s * a21
        r21 = c * a21 - s * a20
        r02, r12, r22 = a02, a12, a22
        if with_jac:
            out_jac[0, i] = px
            out_jac[1, i] = py
            out_jac[2, i] = pz
            out_jac[3, i] = r02
            out_jac[4, i] = r12
            out_jac[5, i] = r22
    # Flange then tcp: both along link 7's z.
    d = FLANGE_OFFSET_M + tcp_offset_m
    tx = px + r02 * d
    ty = py + r12 * d
    tz = pz + r22 * d
    if with_pose:
        out_pos[0] = tx
        out_pos[1] = ty
        out_pos[2] = tz
        t = TCP_ROT_IN_FLANGE
        for k in range(3):
            out_rot[0, k] = r00 * t[0, k] + r01 * t[1, k] + r02 * t[2, k]
            out_rot[1, k] = r10 * t[0, k] + r11 * t[1, k] + r12 * t[2, k]
            out_rot[2, k] = r20 * t[0, k] + r21 * t[1, k] + r22 * t[2, k]
    if with_jac:
        for i in range(7):
            # Linear column: axis x (tcp - anchor).
            zx, zy, zz = out_jac[3, i], out_jac[4, i], out_jac[5, i]
            dx = tx - out_jac[0, i]
            dy = ty - out_jac[1, i]
            dz = tz - out_jac[2, i]
            out_jac[0, i] = zy * dz - zz * dy
            out_jac[1, i] = zz * dx - zx * dz
            out_jac[2, i] = zx * dy - zy * dx


@numba.njit(cache=True)
def fk_tcp(q: np.ndarray, tcp_offset_m: float, out_pos: np.ndarray, out_rot: np.ndarray) -> None:
    """Forward kinematics of the tcp.

    Args:
        q: joint angles (7,), rad.
        tcp_offset_m: flange face to tcp along the flange z (the peg length), m.
        out_pos: receives the tcp position (3,), world frame, m.
        out_rot: receives the tcp rotation matrix (3, 3), tcp frame -> world frame.
    """
    _chain(q, tcp_offset_m, out_pos, out_rot, out_rot, True, False)


@numba.njit(cache=True)
def fk_jacobian_tcp(
    q: np.ndarray,
    tcp_offset_m: float,
    out_pos: np.ndarray,
    out_rot: np.ndarray,
    out_jac: np.ndarray,
) -> None:
    """Forward kinematics and geometric Jacobian of the tcp in one pass over the chain.

    Args:
        q: joint angles (7,), rad.
        tcp_offset_m: flange face to tcp along the flange z (the peg length), m.
        out_pos: receives the tcp position (3,), world frame, m.
        out_rot: receives the tcp rotation matrix (3, 3), tcp frame -> world frame.
        out_jac: receives the geometric Jacobian (6, 7) at the tcp, world frame: rows 0-2
            the tcp's linear velocity (m/s per rad/s), rows 3-5 its angular velocity
            (rad/s per rad/s).
    """
    _chain(q, tcp_offset_m, out_pos, out_rot, out_jac, True, True)


@numba.njit(cache=True)
def jacobian_tcp(q: np.ndarray, tcp_offset_m: float, out_jac: np.ndarray) -> None:
    """Geometric Jacobian (6, 7) at the tcp, world frame; see :func:`fk_jacobian_tcp`.

    Args:
        q: joint angles (7,), rad.
        tcp_offset_m: flange face to tcp along the flange z (the peg length), m.
        out_jac: receives rows 0-2 linear (m/s per rad/s), rows 3-5 angular velocity.
    """
    # with_pose=False: the pose arguments are placeholders of the right types, never written.
    _chain(q, tcp_offset_m, out_jac[0], out_jac, out_jac, False, True)


@numba.njit(cache=True)
def _pose_error(
    target_pos: np.ndarray,
    target_rot: np.ndarray,
    pos: np.ndarray,
    rot: np.ndarray,
    out_err: np.ndarray,
) -> tuple[float, float]:
    """Task-space error (6,) = [target_pos - pos; orientation_error]; returns both norms."""
    for k in range(3):
        out_err[k] = target_pos[k] - pos[k]
    orientation_error(target_rot, rot, out_err[3:6])
    ep = math.sqrt(out_err[0] ** 2 + out_err[1] ** 2 + out_err[2] ** 2)
    er = math.sqrt(out_err[3] ** 2 + out_err[4] ** 2 + out_err[5] ** 2)
    return ep, er


@numba.njit(cache=True)
def ik_dls_ws(
    q_init: np.ndarray,
    target_pos: np.ndarray,
    target_rot: np.ndarray,
    tcp_offset_m: float,
    damping: float,
    max_iters: int,
    tol_pos_m: float,
    tol_rot_rad: float,
    work: np.ndarray,
    out_q: np.ndarray,
) -> int:
    """:func:`ik_dls` with caller-provided scratch space: allocates nothing.

    Args:
        work: scratch buffer (:data:`IK_WORK_SIZE`,) float64, C-contiguous; clobbered.
        (the rest as :func:`ik_dls`.)
    """
    jac = work[0:42].reshape((6, 7))
    a = work[42:78].reshape((6, 6))
    err = work[78:84]
    y = work[84:90]
    pos = work[90:93]
    rot = work[93:102].reshape((3, 3))
    for j in range(7):
        out_q[j] = q_init[j]
    for it in range(max_iters + 1):
        fk_jacobian_tcp(out_q, tcp_offset_m, pos, rot, jac)
        ep, er = _pose_error(target_pos, target_rot, pos, rot, err)
        if ep <= tol_pos_m and er <= tol_rot_rad:
            return it
        if it == max_iters:
            break
        # A = J J^T + damping I (symmetric: lower triangle only), then Cholesky A = L L^T.
        for r in range(6):
            for c in range(r + 1):
                acc = 0.0
                for j in range(7):
                    acc += jac[r, j] * jac[c, j]
                a[r, c] = acc
            a[r, r] += damping
        for r in range(6):
            for c in range(r + 1):
                acc = a[r, c]
                for k in range(c):
                    acc -= a[r, k] * a[c, k]
                if r == c:
                    a[r, r] = math.sqrt(acc)
                else:
                    a[r, c] = acc / a[c, c]
        # Solve L L^T y = err.
        for r in range(6):
            acc = err[r]
            for k in range(r):
                acc -= a[r, k] * y[k]
            y[r] = acc / a[r, r]
        for r in range(5, -1, -1):
            acc = y[r]
            for k in range(r + 1, 6):
                acc -= a[k, r] * y[k]
            y[r] = acc / a[r, r]
        # q <- clip(q + J^T y) to the joint ranges.
        for j in range(7):
            acc = out_q[j]
            for r in range(6):
                acc += jac[r, j] * y[r]
            out_q[j] = min(max(acc, JOINT_LOWER_RAD[j]), JOINT_UPPER_RAD[j])
    return -1


@numba.njit(cache=True)
def ik_dls(
    q_init: np.ndarray,
    target_pos: np.ndarray,
    target_rot: np.ndarray,
    tcp_offset_m: float,
    damping: float,
    max_iters: int,
    tol_pos_m: float,
    tol_rot_rad: float,
    out_q: np.ndarray,
) -> int:
    """Damped-least-squares IK of the tcp pose, warm-started at ``q_init``.

    Each iteration: ``e = [target_pos - p(q); orientation_error(target_rot, R(q))]`` (m, rad,
    world frame), ``dq = J^T (J J^T + damping I)^-1 e``, ``q <- clip(q + dq)`` to
    [:data:`JOINT_LOWER_RAD`, :data:`JOINT_UPPER_RAD`]. Converged when ``|e_pos| <= tol_pos_m``
    and ``|e_rot| <= tol_rot_rad``. For targets within a few cm / 0.15 rad of ``FK(q_init)``
    this takes 1-3 iterations. Allocates one scratch buffer; :func:`ik_dls_ws` does not.

    Args:
        q_init: warm start (7,), rad. If its error is already within tolerance, ``out_q`` is
            an exact copy of it (not clipped) and 0 is returned.
        target_pos: tcp position (3,), world frame, m.
        target_rot: tcp rotation matrix (3, 3), tcp frame -> world frame.
        tcp_offset_m: flange face to tcp along the flange z (the peg length), m.
        damping: ``lambda^2`` added to the diagonal of ``J J^T``; :data:`IK_DAMPING_DEFAULT`
            (1e-4) is a good value.
        max_iters: most updates of q.
        tol_pos_m, tol_rot_rad: convergence tolerances, m and rad.
        out_q: receives the solution (7,), rad (the last iterate if not converged).

    Returns:
        The number of updates used (0 if ``q_init`` already met the tolerances), or -1 if
        not converged within ``max_iters`` (e.g. a target out of reach or beyond a limit).
    """
    work = np.empty(IK_WORK_SIZE)
    return ik_dls_ws(
        q_init,
        target_pos,
        target_rot,
        tcp_offset_m,
        damping,
        max_iters,
        tol_pos_m,
        tol_rot_rad,
        work,
        out_q,
    )


_CALLEES_CRC = source_crc(rotations)
"""CRC-32 of the source of the jitted functions this file's kernels call from other files."""


@numba.njit(cache=True)
def _frozen_constants(out: np.ndarray) -> None:
    """The module constants as the (possibly cached) compiled code sees them, (109,): joint
    limits, tcp rotation, link offsets and rotations, flange offset, callees' CRC."""
    out[0:7] = JOINT_LOWER_RAD
    out[7:14] = JOINT_UPPER_RAD
    out[14:23] = TCP_ROT_IN_FLANGE.ravel()
    out[23:44] = _LINK_POS_M.ravel()
    out[44:107] = _LINK_ROT.ravel()
    out[107] = FLANGE_OFFSET_M
    out[108] = _CALLEES_CRC


def _constants() -> np.ndarray:
    """The same constants as Python has them now, (109,)."""
    parts = (JOINT_LOWER_RAD, JOINT_UPPER_RAD, TCP_ROT_IN_FLANGE, _LINK_POS_M, _LINK_ROT)
    return np.concatenate([p.ravel() for p in parts] + [[FLANGE_OFFSET_M, _CALLEES_CRC]])


# numba's cache is invalidated only by changes to this file, but the constants come from
# rfl/panda_spec.py and the MJCF, and _pose_error calls rfl/control/rotations.py.
recompile_if_stale(
    _frozen_constants,
    _constants(),
    (
        _chain,
        fk_tcp,
        fk_jacobian_tcp,
        jacobian_tcp,
        _pose_error,
        ik_dls_ws,
        ik_dls,
        _frozen_constants,
    ),
)


class IKNotConvergedError(RflError, RuntimeError):
    """:meth:`PandaKinematics.ik` did not reach its tolerances within its iterations."""


class PandaKinematics:
    """Allocating convenience wrapper of the jitted functions, for tests and non-hot code.

    Args:
        tcp_offset_m: flange face to tcp along the flange z (the peg length), m.
    """

    def __init__(self, tcp_offset_m: float = DEFAULT_TCP_OFFSET_M) -> None:
        self.tcp_offset_m = float(tcp_offset_m)
        self.last_ik_iters = 0
        """Iterations used by the last :meth:`ik` call (-1: not converged)."""

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """tcp position (3,) in m and rotation matrix (3, 3), world frame, at q (7,) rad."""
        pos = np.empty(3)
        rot = np.empty((3, 3))
        fk_tcp(np.ascontiguousarray(q, dtype=np.float64), self.tcp_offset_m, pos, rot)
        return pos, rot

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian (6, 7) at the tcp, world frame (linear rows first)."""
        jac = np.empty((6, 7))
        jacobian_tcp(np.ascontiguousarray(q, dtype=np.float64), self.tcp_offset_m, jac)
        return jac

    def ik(
        self,
        target_pos: np.ndarray,
        target_rot: np.ndarray,
        q_init: np.ndarray,
        *,
        damping: float = IK_DAMPING_DEFAULT,
        max_iters: int = IK_MAX_ITERS_DEFAULT,
        tol_pos_m: float = IK_TOL_POS_M_DEFAULT,
        tol_rot_rad: float = IK_TOL_ROT_RAD_DEFAULT,
        strict: bool = True,
    ) -> np.ndarray:
        """Joint angles (7,) rad whose tcp pose is (target_pos (3,) m, target_rot (3, 3)).

        See :func:`ik_dls`. Raises :class:`IKNotConvergedError` if it does not converge,
        unless ``strict`` is False (then the last, joint-limited iterate is returned).
        """
        q = np.empty(7)
        iters = ik_dls(
            np.ascontiguousarray(q_init, dtype=np.float64),
            np.ascontiguousarray(target_pos, dtype=np.float64),
            np.ascontiguousarray(target_rot, dtype=np.float64),
            self.tcp_offset_m,
            float(damping),
            int(max_iters),
            float(tol_pos_m),
            float(tol_rot_rad),
            q,
        )
        self.last_ik_iters = iters
        if iters < 0 and strict:
            raise IKNotConvergedError(
                f"IK did not reach {tol_pos_m} m / {tol_rot_rad} rad in {max_iters} iterations"
            )
        return q
