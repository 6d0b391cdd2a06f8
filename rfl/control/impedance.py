"""Cartesian impedance control of the tcp at 1 kHz, a black box ``f(q, dq, tau, t)``.

The law (world frame, tcp; after the franka_ros Cartesian impedance example, with the
adaptive terms of :mod:`rfl.control.adaptive` when enabled)::

    x, R, J  = FK(q), Jacobian(q)             # the controller's own kinematic model
    e        = [x - x_d ; -rotvec(R_d R^T)]   # pose error, m and rad, shape (6,)
    w        = -K e - D J dq + w_ff - F_a      # tcp wrench, N and Nm
    tau_task = J^T w
    tau_null = (I - J^T J^#T) (k_n (q_n - q) - d_n dq)   # posture in the null space
    tau      = rate_limit(clip(tau_task + tau_null, +-tau_max), tau_prev, 1000 Nm/s)

The set-point (x_d, R_d, K, D, w_ff) arrives at 40 Hz from the state machine and is
low-pass filtered at every 1 ms step (time constant ``filter_time_constant_s``), so the
output torques are smooth. ``D`` defaults to ``2 zeta sqrt(K m)`` plus a floor, so axes
with zero stiffness (force-controlled) stay damped. ``J^#`` is the damped pseudo-inverse
``J^T (J J^T + lambda I)^-1``. Gravity is compensated by the robot below this controller;
Coriolis terms are neglected (the controller has a kinematic model only, and motions are
slow). The controller never reads the simulator: it sees only q, dq, tau.

All arrays live in :class:`ImpedanceState` so that the numba kernel of
:mod:`rfl.sim.loop` can run it without Python.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass, field

import numba
import numpy as np

from rfl import panda_spec
from rfl.checks import check_positive, check_stiffness, check_vector
from rfl.control import adaptive, kinematics, rotations
from rfl.control.adaptive import AdaptiveParams
from rfl.control.jit_cache import recompile_if_stale, source_crc
from rfl.control.kinematics import fk_jacobian_tcp, orientation_error
from rfl.control.setpoint import SetPoint
from rfl.errors import ConfigError
from rfl.panda_spec import TORQUE_LIMITS_NM, TORQUE_RATE_LIMIT_NM_S

# Indices into ImpedanceState.params.
P_TCP_OFFSET = 0
P_FILTER_ALPHA = 1
P_NULL_STIFFNESS = 2
P_NULL_DAMPING = 3
P_RATE_LIMIT_PER_STEP = 4
P_PINV_DAMPING = 5
P_ADAPTIVE = 6
P_DT = 7
N_PARAMS = 8

ImpedanceState = namedtuple(
    "ImpedanceState",
    [
        "params",  # (N_PARAMS,) scalars, see P_* above
        "torque_limits",  # (7,) Nm
        "target_pos",  # (3,) m, set at 40 Hz
        "target_quat",  # (4,) w x y z
        "target_stiffness",  # (6,)
        "target_damping",  # (6,)
        "target_wrench",  # (6,)
        "pos_d",  # (3,) filtered set-point
        "quat_d",  # (4,)
        "stiffness",  # (6,)
        "damping",  # (6,)
        "wrench",  # (6,)
        "q_null",  # (7,) rad, null-space posture
        "tau_prev",  # (7,) Nm, last output (rate limit)
        "adapt",  # adaptive.AdaptiveState arrays (unused when params[P_ADAPTIVE] == 0)
        "work_pos",  # (3,) scratch
        "work_rot",  # (3, 3)
        "work_rot_d",  # (3, 3)
        "work_jac",  # (6, 7)
        "work_err",  # (6,)
    ],
)


CONTROLLERS = ("impedance", "adaptive")
"""The options of the ``controller`` group (``conf/controller/``)."""


@dataclass
class ControllerConfig:
    """The ``controller`` group: the gains of the Cartesian impedance law, and its adaptive
    terms. The schema of ``conf/controller/`` and what :class:`CartesianImpedanceController`
    takes; its ranges are checked here (``__post_init__``), once.

    Stiffness and damping vectors are (x, y, z, rx, ry, rz): N/m, Nm/rad, N s/m, Nm s/rad.

    Attributes:
        name: impedance or adaptive.
        stiffness: Cartesian stiffness (x, y, z in N/m; rx, ry, rz in Nm/rad).
        damping_ratio: damping as a fraction of critical, per axis.
        apparent_mass: per axis mass (kg) and inertia (kg m^2) the damping is computed for.
        min_damping: lower bound of the damping (N s/m, Nm s/rad).
        filter_time_constant_s: first-order filter of the set-point, in s.
        null_stiffness: joint-space posture stiffness in the null space, in Nm/rad.
        pinv_damping: damping of the Jacobian pseudo-inverse (dimensionless).
        adaptive: adapt feed-forward wrench and stiffness (Johannsmeier et al.).
        adaptation: the adaptation law's rates and bounds (rfl/control/adaptive.py).
    """

    name: str = "impedance"
    stiffness: list[float] = field(default_factory=lambda: [1500.0] * 3 + [60.0] * 3)
    damping_ratio: float = 1.0
    apparent_mass: list[float] = field(default_factory=lambda: [2.0] * 3 + [0.05] * 3)
    min_damping: list[float] = field(default_factory=lambda: [20.0] * 3 + [1.0] * 3)
    filter_time_constant_s: float = 0.02
    null_stiffness: float = 10.0
    pinv_damping: float = 1e-4
    adaptive: bool = False
    adaptation: AdaptiveParams = field(default_factory=AdaptiveParams)

    def __post_init__(self) -> None:
        if self.name not in CONTROLLERS:
            raise ConfigError("controller.name", f"unknown controller '{self.name}'")
        for key in ("stiffness", "apparent_mass", "min_damping"):
            check_vector(f"controller.{key}", getattr(self, key), 6)
        for key in ("damping_ratio", "null_stiffness", "pinv_damping"):
            check_positive(f"controller.{key}", getattr(self, key))
        if not self.filter_time_constant_s >= 0:  # also refuses NaN
            raise ConfigError("controller.filter_time_constant_s", "must be >= 0")
        check_stiffness("controller.stiffness", self.stiffness)


def _quat_from_rot(rot: np.ndarray) -> np.ndarray:
    import mujoco

    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, float).ravel())
    return quat


@numba.njit(cache=True)
def quat_to_rot(quat, out):
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    out[0, 0] = 1 - 2 * (y * y + z * z)
    out[0, 1] = 2 * (x * y - w * z)
    out[0, 2] = 2 * (x * z + w * y)
    out[1, 0] = 2 * (x * y + w * z)
    out[1, 1] = 1 - 2 * (x * x + z * z)
    out[1, 2] = 2 * (y * z - w * x)
    out[2, 0] = 2 * (x * z - w * y)
    out[2, 1] = 2 * (y * z + w * x)
    out[2, 2] = 1 - 2 * (x * x + y * y)


@numba.njit(cache=True)
def _filter_setpoint(s):
    a = s.params[P_FILTER_ALPHA]
    for i in range(3):
        s.pos_d[i] += a * (s.target_pos[i] - s.pos_d[i])
    # Normalised linear interpolation of quaternions, on the same hemisphere.
    dot = 0.0
    for i in range(4):
        dot += s.quat_d[i] * s.target_quat[i]
    sign = 1.0 if dot >= 0.0 else -1.0
    norm = 0.0
    for i in range(4):
        s.quat_d[i] += a * (sign * s.target_quat[i] - s.quat_d[i])
        norm += s.quat_d[i] * s.quat_d[i]
    norm = np.sqrt(norm)
    for i in range(4):
        s.quat_d[i] /= norm
    for i in range(6):
        s.stiffness[i] += a * (s.target_stiffness[i] - s.stiffness[i])
        s.damping[i] += a * (s.target_damping[i] - s.damping[i])
        s.wrench[i] += a * (s.target_wrench[i] - s.wrench[i])


@numba.njit(cache=True)
def impedance_step(s, q, dq, tau_measured, out_tau):
    """One 1 kHz step of the controller: torques (7,) in Nm for the readings q, dq, tau.

    ``tau_measured`` (7,) is part of the black-box signature f(q, dq, tau); this law does
    not use it. Updates the filtered set-point, the adaptive terms and ``tau_prev``.
    """
    _filter_setpoint(s)
    fk_jacobian_tcp(q, s.params[P_TCP_OFFSET], s.work_pos, s.work_rot, s.work_jac)
    quat_to_rot(s.quat_d, s.work_rot_d)
    err = s.work_err
    for i in range(3):
        err[i] = s.work_pos[i] - s.pos_d[i]
    orientation_error(s.work_rot_d, s.work_rot, err[3:])
    for i in range(3, 6):
        err[i] = -err[i]
    jac = s.work_jac
    twist = jac @ dq
    stiffness = s.stiffness.copy()
    wrench = s.wrench.copy()
    if s.params[P_ADAPTIVE] != 0.0:
        adaptive.adapt_step(s.adapt, err, twist, s.target_stiffness, s.stiffness, stiffness, wrench)
    w = np.empty(6)
    for i in range(6):
        w[i] = -stiffness[i] * err[i] - s.damping[i] * twist[i] + wrench[i]
    tau = jac.T @ w
    # Null-space posture: (I - J^T J^#T) (k (q_n - q) - d dq), J^# = J^T (J J^T + l I)^-1.
    jjt = jac @ jac.T
    for i in range(6):
        jjt[i, i] += s.params[P_PINV_DAMPING]
    m = np.linalg.solve(jjt, jac)  # (6, 7) = (J J^T + l I)^-1 J
    posture = s.params[P_NULL_STIFFNESS] * (s.q_null - q) - s.params[P_NULL_DAMPING] * dq
    tau += posture - jac.T @ (m @ posture)
    limit_torque(tau, s.tau_prev, s.torque_limits, s.params[P_RATE_LIMIT_PER_STEP], out_tau)
    s.tau_prev[:] = out_tau


@numba.njit(cache=True)
def limit_torque(tau, tau_prev, torque_limits, max_delta, out):
    """Clip torques (7,) to +-limits and their change from ``tau_prev`` to +-max_delta."""
    for i in range(tau.shape[0]):
        v = tau[i]
        if v > tau_prev[i] + max_delta:
            v = tau_prev[i] + max_delta
        elif v < tau_prev[i] - max_delta:
            v = tau_prev[i] - max_delta
        if v > torque_limits[i]:
            v = torque_limits[i]
        elif v < -torque_limits[i]:
            v = -torque_limits[i]
        out[i] = v


_CALLEES_CRC = source_crc(adaptive, kinematics, rotations, panda_spec, panda_spec.PANDA_MJCF_PATH)
"""CRC-32 of the files whose jitted code and constants this file's kernels compile in."""


@numba.njit(cache=True)
def _frozen_callees_crc(out: np.ndarray) -> None:
    out[0] = _CALLEES_CRC


recompile_if_stale(
    _frozen_callees_crc,
    np.array([_CALLEES_CRC]),
    (quat_to_rot, _filter_setpoint, impedance_step, limit_torque, _frozen_callees_crc),
)


class CartesianImpedanceController:
    """The black-box controller: ``reset(q0)``, ``set_target(sp)`` at 40 Hz, ``compute``.

    Args:
        params: the gains and, with ``params.adaptive``, the adaptive law of
            :mod:`rfl.control.adaptive` (``params.adaptation``); see :class:`ControllerConfig`.
        dt_s: the control period of ``compute``, s (the physics timestep, 1 ms).
        tcp_offset_m: flange to tcp along the flange's z (the peg's length), m.
    """

    def __init__(
        self,
        params: ControllerConfig | None = None,
        dt_s: float = 0.001,
        tcp_offset_m: float = 0.070,
    ) -> None:
        self.params = params or ControllerConfig()
        p = self.params
        if not dt_s > 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        self.tcp_offset_m = float(tcp_offset_m)
        adaptive_params = p.adaptation if p.adaptive else None
        scalars = np.zeros(N_PARAMS)
        scalars[P_TCP_OFFSET] = self.tcp_offset_m
        scalars[P_FILTER_ALPHA] = (
            1.0 - np.exp(-dt_s / p.filter_time_constant_s)
            if (p.filter_time_constant_s > 0)
            else 1.0
        )
        scalars[P_NULL_STIFFNESS] = p.null_stiffness
        scalars[P_NULL_DAMPING] = 2.0 * np.sqrt(p.null_stiffness) * 0.5
        scalars[P_RATE_LIMIT_PER_STEP] = TORQUE_RATE_LIMIT_NM_S * dt_s
        scalars[P_PINV_DAMPING] = p.pinv_damping
        scalars[P_ADAPTIVE] = 0.0 if adaptive_params is None else 1.0
        scalars[P_DT] = dt_s
        self.adaptive_params = adaptive_params
        self.state = ImpedanceState(
            params=scalars,
            torque_limits=TORQUE_LIMITS_NM.astype(float).copy(),
            target_pos=np.zeros(3),
            target_quat=np.array([1.0, 0, 0, 0]),
            target_stiffness=np.zeros(6),
            target_damping=np.zeros(6),
            target_wrench=np.zeros(6),
            pos_d=np.zeros(3),
            quat_d=np.array([1.0, 0, 0, 0]),
            stiffness=np.zeros(6),
            damping=np.zeros(6),
            wrench=np.zeros(6),
            q_null=np.zeros(7),
            tau_prev=np.zeros(7),
            adapt=adaptive.make_state(adaptive_params),
            work_pos=np.zeros(3),
            work_rot=np.zeros((3, 3)),
            work_rot_d=np.zeros((3, 3)),
            work_jac=np.zeros((6, 7)),
            work_err=np.zeros(6),
        )
        self._out = np.zeros(7)

    def default_damping(self, stiffness: np.ndarray) -> np.ndarray:
        """``2 zeta sqrt(K m) + d_min``, shape (6,)."""
        p = self.params
        return 2.0 * p.damping_ratio * np.sqrt(
            np.asarray(stiffness) * np.asarray(p.apparent_mass)
        ) + np.asarray(p.min_damping)

    def reset(self, q0: np.ndarray) -> None:
        """Hold the current pose of ``q0`` (7,) rad with the default stiffness."""
        from rfl.control.kinematics import PandaKinematics

        pos, rot = PandaKinematics(self.tcp_offset_m).fk(np.asarray(q0, float))
        s = self.state
        stiffness = np.asarray(self.params.stiffness, float)
        sp = SetPoint(pos_m=pos, rot=rot, stiffness=stiffness)
        self.set_target(sp)
        s.pos_d[:] = s.target_pos
        s.quat_d[:] = s.target_quat
        s.stiffness[:] = s.target_stiffness
        s.damping[:] = s.target_damping
        s.wrench[:] = s.target_wrench
        s.q_null[:] = q0
        s.tau_prev[:] = 0.0
        adaptive.reset_state(s.adapt)

    def set_target(self, setpoint: SetPoint) -> None:
        """Set the set-point (called by the state machine at 40 Hz)."""
        s = self.state
        s.target_pos[:] = setpoint.pos_m
        s.target_quat[:] = _quat_from_rot(setpoint.rot)
        s.target_stiffness[:] = setpoint.stiffness
        s.target_damping[:] = (
            self.default_damping(setpoint.stiffness)
            if setpoint.damping is None
            else setpoint.damping
        )
        s.target_wrench[:] = setpoint.wrench

    def compute(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, t: float) -> np.ndarray:
        """Torques (7,) in Nm for joint readings q (rad), dq (rad/s), tau (Nm) at time t (s).

        The Python entry point; the simulation calls the same :func:`impedance_step` from
        its numba kernel. Returns a new array.
        """
        del t  # the law is time-invariant; t is part of the black-box signature
        impedance_step(
            self.state,
            np.ascontiguousarray(q, float),
            np.ascontiguousarray(dq, float),
            np.ascontiguousarray(tau, float),
            self._out,
        )
        return self._out.copy()
