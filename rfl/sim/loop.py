"""The 1 kHz loop: one numba kernel runs all physics steps of a 40 Hz control period.

Per physics step, with no Python in between::

    q, dq, tau  = qpos[:7], qvel[:7], measured joint torques     # o1
    q_f         = q + d_q                  (joint feedback)       # what f reads
                | IK(FK(q) + d_pose)       (pose feedback, DLS warm-started at q)
    tau_c       = f(q_f, dq, tau)                                 # the black-box controller
    tau_c      += d_tau                    (joint effort)
                | J(q)^T d_wrench          (wrench)
    tau_c       = d_tau                    (scratch: the policy replaces f)
    tau_cmd     = robot_limits(tau_c)                             # +-limits, 1000 Nm/s
    ctrl = tau_cmd;  mj_step2;  mj_step1                          # kinematics stay current

The residual (:class:`rfl.residual.ResidualCommand`) is held for the whole period; all
zero, the result is bit-for-bit the controller's. The step order (``mj_step2`` then
``mj_step1``) is dm_control's "legacy step": after each step, positions, sensors and
contacts describe the new state.

The kernel also keeps the episode's statistics (worst peg-fixture penetration from the
contact sensor, largest |torque|, largest torque rate) and, when asked, writes one trace
row per step. It stops early and reports a fault on a MuJoCo warning or a non-finite
state, so a diverged simulation ends the episode as a failure.
"""

from __future__ import annotations

import numba
import numpy as np

from rfl import panda_spec
from rfl.control import adaptive, impedance, kinematics, rotations
from rfl.control.impedance import impedance_step, limit_torque
from rfl.control.jit_cache import recompile_if_stale, source_crc
from rfl.control.kinematics import (
    IK_DAMPING_DEFAULT,
    IK_MAX_ITERS_DEFAULT,
    IK_TOL_POS_M_DEFAULT,
    IK_TOL_ROT_RAD_DEFAULT,
    IK_WORK_SIZE,
    fk_tcp,
    ik_dls_ws,
    jacobian_tcp,
    rotvec_to_mat,
)
from rfl.residual import base as residual_base
from rfl.residual.base import (
    EFFORT_JOINT,
    EFFORT_REPLACE,
    EFFORT_WRENCH,
    FEEDBACK_JOINT,
    FEEDBACK_POSE,
)
from rfl.sim import libmujoco, sector_cull
from rfl.sim.libmujoco import mj_step1, mj_step2
from rfl.sim.sector_cull import cull_sectors, restore_sectors

N_ARM = 7

STATUS_OK = 0
STATUS_WARNING = 1
STATUS_NONFINITE = 2

# Indices of the episode statistics array.
STAT_MAX_PENETRATION_M = 0
STAT_MAX_ABS_TORQUE_NM = 1
STAT_MAX_TORQUE_RATE_NM_S = 2
STAT_PHYSICS_STEPS = 3
N_STATS = 4

# Trace columns: t, state, q(7), dq(7), tau_cmd(7), tcp pos(3), tcp xmat(9), force(3), torque(3)
TRACE_COLUMNS = (
    ["t", "state"]
    + [f"q{i}" for i in range(1, 8)]
    + [f"dq{i}" for i in range(1, 8)]
    + [f"tau_cmd{i}" for i in range(1, 8)]
    + ["tcp_x", "tcp_y", "tcp_z"]
    + [f"tcp_r{i}{j}" for i in range(3) for j in range(3)]
    + ["force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z"]
)
N_TRACE = len(TRACE_COLUMNS)


def entry_point(dispatcher, args: tuple):
    """The compiled code of the numba ``dispatcher`` for the types of ``args``, callable as
    ``entry(*args)`` without the dispatcher's type resolution (~13 us a call here, most of
    it the controller's named tuple of arrays; the compiled code is the same).

    Call it only with arguments of the same types as ``args`` (the same kinds of arrays,
    ints and floats): it converts them as that signature says, without checking. Falls back
    to ``dispatcher`` itself where no compiled overload matches (or it is not a numba
    dispatcher, e.g. a wrapper around one).
    """
    overloads = getattr(dispatcher, "overloads", None)  # None: not a numba dispatcher
    compiled = None if overloads is None else overloads.get(tuple(map(numba.typeof, args)))
    return dispatcher if compiled is None else compiled.entry_point


@numba.njit(cache=True)
def run_period(
    model_ptr,
    data_ptr,
    qpos,
    qvel,
    ctrl,
    t0,
    warning_numbers,
    tau_measured,
    contact_sensor,
    tcp_pos,
    tcp_xmat,
    wrench_sensor,
    controller,
    feedback_mode,
    effort_mode,
    d_q,
    d_pose,
    d_tau,
    d_wrench,
    tcp_offset_m,
    robot_tau_prev,
    robot_limits,
    robot_max_delta,
    n_steps,
    dt,
    stats,
    trace,
    trace_row,
    state_code,
    cull_arrays,
):
    """Run ``n_steps`` physics steps; returns (status, steps done, next trace row).

    Array arguments are views into the MuJoCo data (``qpos``, ``qvel``, ``ctrl``,
    ``warning_numbers``, sensor slices) or the controller's and residual's state; ``t0``
    is the simulation time at the first step, s. ``trace`` is (rows, N_TRACE) or (0, N_TRACE) for no
    trace. ``cull_arrays`` (:class:`rfl.sim.sector_cull.SectorCullArrays`) culls the peg-sector
    pairs that cannot touch before each ``mj_step1``; the model's bits are restored on return.
    """
    q_ctrl = np.empty(N_ARM)
    tau_c = np.empty(N_ARM)
    tau_cmd = np.empty(N_ARM)
    pos = np.empty(3)
    rot = np.empty((3, 3))
    delta_rot = np.empty((3, 3))
    jac = np.empty((6, N_ARM))
    ik_work = np.empty(IK_WORK_SIZE)
    if feedback_mode == FEEDBACK_POSE:
        rotvec_to_mat(d_pose[3:], delta_rot)
    # MuJoCo resets a diverged state (zeroing every counter, then counting its warning):
    # compare the counters one by one, not their sum.
    warnings_before = warning_numbers.copy()
    record = trace.shape[0] > 0
    cull = cull_arrays.geoms.shape[0] > 0
    for step in range(n_steps):
        q = qpos[:N_ARM]
        dq = qvel[:N_ARM]
        if feedback_mode == FEEDBACK_JOINT:
            for i in range(N_ARM):
                q_ctrl[i] = q[i] + d_q[i]
        elif feedback_mode == FEEDBACK_POSE:
            fk_tcp(q, tcp_offset_m, pos, rot)
            for i in range(3):
                pos[i] += d_pose[i]
            ik_dls_ws(
                q,
                pos,
                delta_rot @ rot,
                tcp_offset_m,
                IK_DAMPING_DEFAULT,
                IK_MAX_ITERS_DEFAULT,
                IK_TOL_POS_M_DEFAULT,
                IK_TOL_ROT_RAD_DEFAULT,
                ik_work,
                q_ctrl,
            )
        else:
            q_ctrl[:] = q
        impedance_step(controller, q_ctrl, dq, tau_measured, tau_c)
        if effort_mode == EFFORT_JOINT:
            for i in range(N_ARM):
                tau_c[i] += d_tau[i]
        elif effort_mode == EFFORT_WRENCH:
            jacobian_tcp(q, tcp_offset_m, jac)
            tau_c += jac.T @ d_wrench
        elif effort_mode == EFFORT_REPLACE:
            tau_c[:] = d_tau
        limit_torque(tau_c, robot_tau_prev, robot_limits, robot_max_delta, tau_cmd)
        max_rate = 0.0
        for i in range(N_ARM):
            rate = abs(tau_cmd[i] - robot_tau_prev[i]) / dt
            if rate > max_rate:
                max_rate = rate
            robot_tau_prev[i] = tau_cmd[i]
            ctrl[i] = tau_cmd[i]
            if abs(tau_cmd[i]) > stats[STAT_MAX_ABS_TORQUE_NM]:
                stats[STAT_MAX_ABS_TORQUE_NM] = abs(tau_cmd[i])
        if max_rate > stats[STAT_MAX_TORQUE_RATE_NM_S]:
            stats[STAT_MAX_TORQUE_RATE_NM_S] = max_rate
        if record and trace_row < trace.shape[0]:
            row = trace[trace_row]
            row[0] = t0 + step * dt
            row[1] = state_code
            for i in range(N_ARM):
                row[2 + i] = q[i]
                row[9 + i] = dq[i]
                row[16 + i] = tau_cmd[i]
            for i in range(3):
                row[23 + i] = tcp_pos[i]
            for i in range(9):
                row[26 + i] = tcp_xmat[i]
            for i in range(6):
                row[35 + i] = wrench_sensor[i]
            trace_row += 1
        mj_step2(model_ptr, data_ptr)
        if cull:  # mj_step1's collision is at the joint angles mj_step2 has just integrated
            cull_sectors(qpos[:N_ARM], tcp_offset_m, cull_arrays)
        mj_step1(model_ptr, data_ptr)
        stats[STAT_PHYSICS_STEPS] += 1
        if contact_sensor[0] > 0.0 and -contact_sensor[1] > stats[STAT_MAX_PENETRATION_M]:
            stats[STAT_MAX_PENETRATION_M] = -contact_sensor[1]
        for k in range(warning_numbers.shape[0]):
            if warning_numbers[k] != warnings_before[k]:
                restore_sectors(cull_arrays)
                return STATUS_WARNING, step + 1, trace_row
        for i in range(N_ARM):
            if not (np.isfinite(qpos[i]) and np.isfinite(qvel[i])):
                restore_sectors(cull_arrays)
                return STATUS_NONFINITE, step + 1, trace_row
    restore_sectors(cull_arrays)
    return STATUS_OK, n_steps, trace_row


_CALLEES_CRC = source_crc(
    impedance,
    adaptive,
    kinematics,
    rotations,
    panda_spec,
    panda_spec.PANDA_MJCF_PATH,
    residual_base,
    libmujoco,
    sector_cull,
)
"""CRC-32 of the files whose jitted code and constants :func:`run_period` compiles in."""


@numba.njit(cache=True)
def _frozen_callees_crc(out: np.ndarray) -> None:
    out[0] = _CALLEES_CRC


recompile_if_stale(_frozen_callees_crc, np.array([_CALLEES_CRC]), (run_period, _frozen_callees_crc))
