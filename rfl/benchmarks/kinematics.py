"""The controller's kinematic model, per call (figures ``fk_jacobian_us``, ``ik_dls_us``).

Part of the ``control`` group of ``python -m rfl.bench``. The kernels are those of
:mod:`rfl.control.kinematics`; each figure times a loop inside one jitted function, so no
Python call overhead is included.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numba
import numpy as np

from rfl.control.kinematics import (
    DEFAULT_TCP_OFFSET_M,
    IK_DAMPING_DEFAULT,
    IK_MAX_ITERS_DEFAULT,
    IK_TOL_POS_M_DEFAULT,
    IK_TOL_ROT_RAD_DEFAULT,
    fk_jacobian_tcp,
    fk_tcp,
    ik_dls,
    rotvec_to_mat,
)


@numba.njit  # not cached: numba would not see edits of the code it times
def _fk_jacobian_loop(q: np.ndarray, tcp_offset_m: float, n: int) -> float:
    """n calls of fk_jacobian_tcp at slightly varying q (defeats hoisting); a checksum."""
    pos = np.empty(3)
    rot = np.empty((3, 3))
    jac = np.empty((6, 7))
    q_work = q.copy()
    acc = 0.0
    for i in range(n):
        q_work[0] = q[0] + 1e-9 * (i & 7)
        fk_jacobian_tcp(q_work, tcp_offset_m, pos, rot, jac)
        acc += pos[0] + jac[0, 0]
    return acc


@numba.njit  # not cached: numba would not see edits of the code it times
def _ik_loop(
    q: np.ndarray, target_pos: np.ndarray, target_rot: np.ndarray, tcp_offset_m: float, n: int
) -> int:
    """n identical ik_dls calls (fresh scratch each, as ik_dls does); the summed iterations."""
    out_q = np.empty(7)
    total = 0
    for _ in range(n):
        total += ik_dls(
            q,
            target_pos,
            target_rot,
            tcp_offset_m,
            IK_DAMPING_DEFAULT,
            IK_MAX_ITERS_DEFAULT,
            IK_TOL_POS_M_DEFAULT,
            IK_TOL_ROT_RAD_DEFAULT,
            out_q,
        )
    return total


def kinematics_figures() -> dict[str, float]:
    """Timings of the controller's kinematics, in microseconds per call.

    Each figure is the best of 5 repeats of a loop *inside one jitted function* (so no
    Python call overhead is included), after a warm-up that compiles or loads the cache:

    - ``fk_jacobian_us``: one :func:`~rfl.control.kinematics.fk_jacobian_tcp` (loop of
      20000 calls).
    - ``ik_dls_us``: one :func:`~rfl.control.kinematics.ik_dls` (scratch allocation
      included) to a target offset by 1 cm along each axis and 0.05 rad about each axis
      from the tcp pose at q = [0, -0.1, 0, -2.2, 0, 2.1, pi/4] (loop of 2000 calls).
    - ``ik_dls_iters``: the iterations that call uses.
    """
    q = np.array([0.0, -0.1, 0.0, -2.2, 0.0, 2.1, np.pi / 4])
    pos = np.empty(3)
    rot = np.empty((3, 3))
    fk_tcp(q, DEFAULT_TCP_OFFSET_M, pos, rot)
    delta_rot = np.empty((3, 3))
    rotvec_to_mat(np.array([0.05, 0.05, 0.05]), delta_rot)
    target_pos = pos + 0.01
    target_rot = delta_rot @ rot

    def best_of(fn: Callable[[int], object], n: int) -> float:
        fn(1)  # warm-up: compile or load from cache
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            fn(n)
            times.append((time.perf_counter() - t0) / n)
        return min(times) * 1e6

    fk_us = best_of(lambda n: _fk_jacobian_loop(q, DEFAULT_TCP_OFFSET_M, n), 20000)
    ik_us = best_of(lambda n: _ik_loop(q, target_pos, target_rot, DEFAULT_TCP_OFFSET_M, n), 2000)
    iters = _ik_loop(q, target_pos, target_rot, DEFAULT_TCP_OFFSET_M, 1)
    return {"fk_jacobian_us": fk_us, "ik_dls_us": ik_us, "ik_dls_iters": float(iters)}
