"""The Cartesian impedance controller against an independent numpy evaluation of its law.

Every expected torque here is computed in the test from ``PandaKinematics`` (FK and the
Jacobian) and the controller's parameters with plain numpy, not by calling the kernel.
Where a test needs the *filtered* set-point to equal the target (no filter transient), it
copies the ``target_*`` arrays into the filter state (``pos_d``, ``quat_d``, ``stiffness``,
``damping``, ``wrench``) as ``reset`` does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfl.control.impedance import (
    P_FILTER_ALPHA,
    P_NULL_DAMPING,
    P_NULL_STIFFNESS,
    P_PINV_DAMPING,
    P_RATE_LIMIT_PER_STEP,
    CartesianImpedanceController,
    ControllerConfig,
    limit_torque,
)
from rfl.control.kinematics import PandaKinematics
from rfl.control.setpoint import SetPoint
from rfl.sim.panda import TORQUE_LIMITS_NM, TORQUE_RATE_LIMIT_NM_S
from rfl.sim.task import HOME_Q_RAD

DT_S = 0.001
ZERO7 = np.zeros(7)
# A configuration away from HOME_Q_RAD (the null-space posture after reset(HOME_Q_RAD)).
Q_OFF = HOME_Q_RAD + np.array([0.03, -0.02, 0.04, 0.02, -0.03, 0.02, -0.04])


def rotvec_to_mat(v: np.ndarray) -> np.ndarray:
    """Rodrigues' formula, independent of the module under test."""
    th = float(np.linalg.norm(v))
    if th == 0.0:
        return np.eye(3)
    k = np.asarray(v, float) / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * kx + (1 - math.cos(th)) * kx @ kx


def make_controller(**kwargs) -> tuple[CartesianImpedanceController, PandaKinematics]:
    ctrl = CartesianImpedanceController(ControllerConfig(**kwargs), dt_s=DT_S)
    return ctrl, PandaKinematics(ctrl.tcp_offset_m)


def hold_setpoint(ctrl: CartesianImpedanceController, sp: SetPoint) -> None:
    """set_target, then make the filtered set-point equal to the target (no transient)."""
    ctrl.set_target(sp)
    s = ctrl.state
    s.pos_d[:] = s.target_pos
    s.quat_d[:] = s.target_quat
    s.stiffness[:] = s.target_stiffness
    s.damping[:] = s.target_damping
    s.wrench[:] = s.target_wrench


def null_projection(ctrl: CartesianImpedanceController, jac: np.ndarray, q: np.ndarray):
    """(I - J^T J^#T) k_n (q_n - q) with J^# = J^T (J J^T + lambda I)^-1, and J^#T."""
    s = ctrl.state
    lam = s.params[P_PINV_DAMPING]
    jpinv_t = np.linalg.inv(jac @ jac.T + lam * np.eye(6)) @ jac  # J^#T, (6, 7)
    posture = s.params[P_NULL_STIFFNESS] * (s.q_null - q)
    return (np.eye(7) - jac.T @ jpinv_t) @ posture, jpinv_t


# ---- compensation terms only -------------------------------------------------------------


def test_zero_error_at_the_null_posture_gives_zero_torque():
    ctrl, _ = make_controller()
    ctrl.reset(HOME_Q_RAD)
    for _ in range(5):
        tau = ctrl.compute(HOME_Q_RAD, ZERO7, ZERO7, 0.0)
        np.testing.assert_allclose(tau, 0.0, atol=1e-12)


def test_zero_error_away_from_the_null_posture_gives_only_the_null_space_term():
    ctrl, kin = make_controller()
    ctrl.reset(HOME_Q_RAD)  # null posture: HOME_Q_RAD
    pos, rot = kin.fk(Q_OFF)
    hold_setpoint(ctrl, SetPoint(pos_m=pos, rot=rot, stiffness=np.array(ctrl.params.stiffness)))
    expected, jpinv_t = null_projection(ctrl, kin.jacobian(Q_OFF), Q_OFF)
    # Small enough that the 1 Nm/step rate limit from tau_prev = 0 is not engaged.
    assert 0.02 < np.abs(expected).max() < ctrl.state.params[P_RATE_LIMIT_PER_STEP]
    tau = ctrl.compute(Q_OFF, ZERO7, ZERO7, 0.0)
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-10)
    # The posture term produces (almost) no tcp wrench: only the lambda-regularisation
    # leaks through, J^#T (I - J^T J^#T) p = lambda (J J^T + lambda I)^-1 J^#T p, i.e.
    # ~lambda / sigma^2 (< 1 %) of the wrench the bare posture torque p would make.
    jac = kin.jacobian(Q_OFF)
    lam = ctrl.state.params[P_PINV_DAMPING]
    posture = ctrl.state.params[P_NULL_STIFFNESS] * (HOME_Q_RAD - Q_OFF)
    bare_wrench = jpinv_t @ posture
    leak = lam * np.linalg.solve(jac @ jac.T + lam * np.eye(6), bare_wrench)
    np.testing.assert_allclose(jpinv_t @ tau, leak, rtol=1e-6, atol=1e-14)
    assert np.abs(jpinv_t @ tau).max() < 1e-2 * np.abs(bare_wrench).max()
    assert np.abs(jpinv_t @ tau).max() < 5e-4  # N / Nm


# ---- the task-space terms -----------------------------------------------------------------


def test_position_error_along_x_gives_minus_J_transpose_K_e():
    ctrl, kin = make_controller()
    q = HOME_Q_RAD.copy()
    ctrl.reset(q)  # null posture = q: the null term is zero
    pos, rot = kin.fk(q)
    e = np.array([0.0004, 0.0, 0.0])  # x - x_d
    stiffness = np.array(ctrl.params.stiffness)
    hold_setpoint(ctrl, SetPoint(pos_m=pos - e, rot=rot, stiffness=stiffness))
    expected = kin.jacobian(q).T @ (-stiffness * np.concatenate([e, np.zeros(3)]))
    # Small enough to pass the rate limiter (1 Nm per step from tau_prev = 0) in one step.
    assert 0.1 < np.abs(expected).max() < 1.0
    np.testing.assert_allclose(ctrl.compute(q, ZERO7, ZERO7, 0.0), expected, atol=1e-9)
    # The restoring force pushes the tcp back along -x: J^#T tau ~ -K e.
    jac = kin.jacobian(q)
    wrench = np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), jac) @ expected
    assert wrench[0] == pytest.approx(-stiffness[0] * e[0], rel=1e-2)


def test_larger_position_error_settles_through_the_rate_limiter():
    """Above 1 Nm the output ramps at 1 Nm per step (from tau_prev = 0), then settles.

    The test calls compute repeatedly at a fixed q until the rate limiter is out of play
    and checks the settled value against the unlimited law, and every step's change.
    """
    ctrl, kin = make_controller()
    q = Q_OFF.copy()
    ctrl.reset(HOME_Q_RAD)
    pos, rot = kin.fk(q)
    e = np.array([0.006, 0.0, 0.0])
    stiffness = np.array(ctrl.params.stiffness)
    hold_setpoint(ctrl, SetPoint(pos_m=pos - e, rot=rot, stiffness=stiffness))
    jac = kin.jacobian(q)
    null, _ = null_projection(ctrl, jac, q)
    expected = jac.T @ (-stiffness * np.concatenate([e, np.zeros(3)])) + null
    assert 1.5 < np.abs(expected).max() < 8.0  # needs a few steps, far from the 12 Nm limit
    prev = np.zeros(7)
    outputs = []
    for _ in range(15):
        tau = ctrl.compute(q, ZERO7, ZERO7, 0.0)
        assert np.abs(tau - prev).max() <= 1.0 + 1e-12
        prev = tau
        outputs.append(tau)
    # The first step is rate-limited on the largest joint, the last ones are settled.
    assert np.abs(outputs[0]).max() == pytest.approx(1.0)
    np.testing.assert_allclose(outputs[-1], expected, atol=1e-9)
    np.testing.assert_allclose(ctrl.state.tau_prev, outputs[-1])


def test_feed_forward_wrench_with_zero_error_gives_J_transpose_w():
    ctrl, kin = make_controller()
    q = Q_OFF.copy()
    ctrl.reset(HOME_Q_RAD)
    pos, rot = kin.fk(q)
    w = np.array([0.8, -0.6, -1.2, 0.05, -0.04, 0.03])
    sp = SetPoint(pos_m=pos, rot=rot, stiffness=np.array(ctrl.params.stiffness), wrench=w)
    hold_setpoint(ctrl, sp)
    jac = kin.jacobian(q)
    null, _ = null_projection(ctrl, jac, q)
    expected = jac.T @ w + null
    assert np.abs(expected).max() < 1.0  # one step, no rate limiting
    np.testing.assert_allclose(ctrl.compute(q, ZERO7, ZERO7, 0.0), expected, atol=1e-9)


def test_orientation_error_gives_a_restoring_torque():
    ctrl, kin = make_controller()
    q = HOME_Q_RAD.copy()
    ctrl.reset(q)
    pos, rot = kin.fk(q)
    phi = np.array([0.0, 0.0, 0.004])  # desired = exp(phi) R: the tcp must turn by +phi
    stiffness = np.array(ctrl.params.stiffness)
    hold_setpoint(ctrl, SetPoint(pos_m=pos, rot=rotvec_to_mat(phi) @ rot, stiffness=stiffness))
    # e_rot = -rotvec(R_d R^T) = -phi; w = -K e = +K phi (turns towards R_d).
    expected = kin.jacobian(q).T @ (stiffness * np.concatenate([np.zeros(3), phi]))
    assert np.abs(expected).max() > 0.1
    np.testing.assert_allclose(ctrl.compute(q, ZERO7, ZERO7, 0.0), expected, atol=1e-8)


def test_damping_opposes_the_tcp_twist():
    ctrl, kin = make_controller()
    q = HOME_Q_RAD.copy()
    ctrl.reset(q)
    jac = kin.jacobian(q)
    dq = np.array([0.005, -0.005, 0.01, 0.0, 0.005, -0.01, 0.005])
    d = ctrl.state.damping.copy()
    d_n = ctrl.state.params[P_NULL_DAMPING]
    lam = ctrl.state.params[P_PINV_DAMPING]
    jpinv_t = np.linalg.inv(jac @ jac.T + lam * np.eye(6)) @ jac
    # q is the null posture: the null-space term is only its damping, -d_n dq, projected.
    expected = jac.T @ (-d * (jac @ dq)) + (np.eye(7) - jac.T @ jpinv_t) @ (-d_n * dq)
    assert np.abs(expected).max() < 1.0
    np.testing.assert_allclose(ctrl.compute(q, dq, ZERO7, 0.0), expected, atol=1e-9)
    np.testing.assert_allclose(d, ctrl.default_damping(np.array(ctrl.params.stiffness)))


# ---- limits -------------------------------------------------------------------------------


def test_huge_error_saturates_at_the_torque_limits_at_1_nm_per_step():
    ctrl, kin = make_controller()
    q = HOME_Q_RAD.copy()
    ctrl.reset(q)
    pos, rot = kin.fk(q)
    e = np.array([1.5, -1.0, 1.2])
    phi = np.array([0.8, -0.5, 0.6])
    stiffness = np.array(ctrl.params.stiffness)
    hold_setpoint(ctrl, SetPoint(pos_m=pos - e, rot=rotvec_to_mat(phi) @ rot, stiffness=stiffness))
    unlimited = kin.jacobian(q).T @ (-stiffness * np.concatenate([e, -phi]))
    assert np.all(np.abs(unlimited) > 2 * TORQUE_LIMITS_NM)  # every joint saturates
    limits = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
    np.testing.assert_array_equal(ctrl.state.torque_limits, limits)
    max_delta = TORQUE_RATE_LIMIT_NM_S * DT_S
    assert max_delta == 1.0
    prev = np.zeros(7)
    for step in range(1, 101):
        tau = ctrl.compute(q, ZERO7, ZERO7, 0.0)
        assert np.abs(tau - prev).max() <= max_delta + 1e-12
        assert np.all(np.abs(tau) <= limits)
        if step <= 12:  # still ramping on every joint: exactly 1 Nm per step
            np.testing.assert_allclose(np.abs(tau), step, rtol=0, atol=1e-12)
        prev = tau
    np.testing.assert_array_equal(tau, np.sign(unlimited) * limits)


def test_limit_torque_clips_rate_then_magnitude():
    limits = TORQUE_LIMITS_NM.astype(float)
    prev = np.array([86.5, -86.5, 0.0, 10.0, 11.8, -11.8, 0.0])
    tau = np.array([100.0, -100.0, 0.3, -10.0, 50.0, -50.0, np.inf])
    out = np.empty(7)
    limit_torque(tau, prev, limits, 1.0, out)
    np.testing.assert_array_equal(out, [87.0, -87.0, 0.3, 9.0, 12.0, -12.0, 1.0])


# ---- the set-point filter -----------------------------------------------------------------


@pytest.mark.parametrize("time_constant_s", [0.02, 0.01])
def test_setpoint_filter_is_first_order_with_its_time_constant(time_constant_s):
    ctrl, kin = make_controller(filter_time_constant_s=time_constant_s)
    q = HOME_Q_RAD.copy()
    ctrl.reset(q)
    pos, rot = kin.fk(q)
    alpha = ctrl.state.params[P_FILTER_ALPHA]
    assert alpha == pytest.approx(1.0 - math.exp(-DT_S / time_constant_s))
    step = np.array([0.004, 0.0, 0.0])
    ctrl.set_target(SetPoint(pos_m=pos + step, rot=rot, stiffness=np.array(ctrl.params.stiffness)))
    fractions, taus = [], []
    for _ in range(200):
        taus.append(ctrl.compute(q, ZERO7, ZERO7, 0.0))
        fractions.append((ctrl.state.pos_d[0] - pos[0]) / step[0])
    fractions = np.array(fractions)
    # Monotone approach from below, no overshoot; other axes untouched.
    assert np.all(np.diff(fractions) > 0) and fractions[-1] < 1.0 + 1e-12
    np.testing.assert_allclose(ctrl.state.pos_d[1:], pos[1:], atol=1e-15)
    np.testing.assert_allclose(fractions, 1.0 - (1.0 - alpha) ** np.arange(1, 201), atol=1e-12)
    n63 = int(np.argmax(fractions >= 1.0 - math.exp(-1.0))) + 1  # steps to 63 %
    assert abs(n63 - time_constant_s / DT_S) <= 2
    # The output torque changes gradually: no step-to-step jump anywhere near the final one
    # (which here is reached without the rate limiter being active after the first step).
    taus = np.array(taus)
    final = taus[-1]
    assert np.abs(final).max() > 1.0
    jumps = np.abs(np.diff(taus, axis=0)).max(axis=1)
    assert jumps.max() < 0.2 * np.abs(final).max()
    assert np.abs(taus[0]).max() < 0.1 * np.abs(final).max()


def test_zero_time_constant_passes_the_target_through():
    ctrl, kin = make_controller(filter_time_constant_s=0.0)
    ctrl.reset(HOME_Q_RAD)
    pos, rot = kin.fk(HOME_Q_RAD)
    assert ctrl.state.params[P_FILTER_ALPHA] == 1.0
    ctrl.set_target(SetPoint(pos_m=pos + 0.001, rot=rot, stiffness=np.full(6, 10.0)))
    ctrl.compute(HOME_Q_RAD, ZERO7, ZERO7, 0.0)
    np.testing.assert_allclose(ctrl.state.pos_d, pos + 0.001, atol=1e-15)
    np.testing.assert_allclose(ctrl.state.stiffness, 10.0)


# ---- construction -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("stiffness", [1500.0] * 5),
        ("stiffness", [1500.0, 1500.0, -1.0, 60.0, 60.0, 60.0]),
        ("apparent_mass", [2.0] * 7),
        ("apparent_mass", [2.0, 2.0, 2.0, 0.05, -0.05, 0.05]),
        ("min_damping", [20.0] * 3 + [1.0, 1.0, float("nan")]),
        ("min_damping", [[20.0] * 6]),
    ],
)
def test_bad_vector_params_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        CartesianImpedanceController(ControllerConfig(**{field: value}))


def test_bad_time_constant_or_timestep_raise():
    with pytest.raises(ValueError, match="filter_time_constant_s"):
        CartesianImpedanceController(ControllerConfig(filter_time_constant_s=-0.01))
    with pytest.raises(ValueError, match="dt_s"):
        CartesianImpedanceController(ControllerConfig(), dt_s=0.0)


@pytest.mark.filterwarnings("ignore:invalid value encountered in sqrt")
@pytest.mark.parametrize("field", ["damping_ratio", "null_stiffness", "pinv_damping"])
def test_negative_scalar_params_raise_naming_the_field(field):
    with pytest.raises(ValueError, match=field):
        CartesianImpedanceController(ControllerConfig(**{field: -1.0}))
