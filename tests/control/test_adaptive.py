"""The adaptive impedance law: bounds, rates, forgetting, signs, gating, end to end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfl.control import adaptive
from rfl.control.adaptive import AdaptiveParams
from rfl.control.impedance import CartesianImpedanceController, ControllerConfig
from rfl.control.kinematics import PandaKinematics
from rfl.control.setpoint import SetPoint
from rfl.sim.task import HOME_Q_RAD

K0 = np.array([1500.0] * 3 + [60.0] * 3)
W_FF = np.array([1.0, -2.0, 3.0, 0.1, -0.2, 0.3])


def step(state, err, twist, k0=K0, k_target=None, w_ff=W_FF):
    """One adapt_step; returns the adapted (stiffness, wrench) (6,) each."""
    out_k = np.array(k0, float)
    out_w = np.array(w_ff, float)
    target = np.array(k0 if k_target is None else k_target, float)
    adaptive.adapt_step(
        state,
        np.asarray(err, float),
        np.asarray(twist, float),
        target,
        np.array(k0, float),
        out_k,
        out_w,
    )
    return out_k, out_w


def test_make_state_copies_the_params_and_starts_at_zero():
    p = AdaptiveParams()
    s = adaptive.make_state(p)
    np.testing.assert_array_equal(s.f_max, p.f_max)
    np.testing.assert_array_equal(s.f_adapt, 0.0)
    np.testing.assert_array_equal(s.k_adapt, 0.0)
    s.f_adapt[:] = 1.0
    s.k_adapt[:] = 1.0
    adaptive.reset_state(s)
    np.testing.assert_array_equal(s.f_adapt, 0.0)
    np.testing.assert_array_equal(s.k_adapt, 0.0)


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_adversarial_inputs_stay_bounded_and_rate_limited(scale):
    """Random large errors and twists, adversarially arranged in 2.5 s blocks.

    Blocks 0-3 hold the signs of the error and of ``eps * e`` (stiffen / soften) so that
    every term is driven onto each of its bounds; block 4 has fully random signs. The
    magnitudes are random at every step.
    """
    p = AdaptiveParams()
    s = adaptive.make_state(p)
    rng = np.random.default_rng(12345)
    f_max, k_max = np.array(p.f_max), np.array(p.k_max)
    rate_f, rate_k = np.array(p.rate_f), np.array(p.rate_k)
    blocks = [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (0.0, 0.0)]
    f_hist, k_hist, out_k_hist, out_w_hist = [np.zeros(6)], [np.zeros(6)], [], []
    for err_sign, stiffen in blocks:
        for _ in range(2500):
            mag = np.abs(rng.normal(0.0, scale, 6)) + 0.1 * scale
            if err_sign == 0.0:
                err = rng.normal(0.0, scale, 6)
                twist = rng.normal(0.0, 30.0 * scale, 6)
            else:
                err = err_sign * mag
                # stiffen: twist along the error (eps e > 0); soften: a twist back towards
                # the set-point larger than kappa e (eps e < 0).
                twist = stiffen * err_sign * np.abs(rng.normal(0.0, 30.0 * scale, 6))
                if stiffen < 0:
                    twist -= err_sign * 30.0 * mag
            out_k, out_w = step(s, err, twist)
            f_hist.append(s.f_adapt.copy())
            k_hist.append(s.k_adapt.copy())
            out_k_hist.append(out_k)
            out_w_hist.append(out_w)
    f, k = np.array(f_hist), np.array(k_hist)
    assert np.all(np.abs(f) <= f_max)
    assert np.all(K0 + k >= 0.5 * K0 - 1e-9)
    assert np.all(K0 + k <= k_max + 1e-9)
    assert np.all(np.abs(np.diff(f, axis=0)) <= rate_f + 1e-15)
    assert np.all(np.abs(np.diff(k, axis=0)) <= rate_k + 1e-12)
    np.testing.assert_array_equal(np.array(out_k_hist), K0 + k[1:])
    np.testing.assert_array_equal(np.array(out_w_hist), W_FF - f[1:])
    if scale >= 1.0:  # the test really drove every term onto both of its bounds
        assert np.all(f.max(axis=0) >= f_max - 1e-12)
        assert np.all(f.min(axis=0) <= -f_max + 1e-12)
        assert np.all((K0 + k).max(axis=0) >= k_max - 1e-9)
        assert np.all((K0 + k).min(axis=0) <= 0.5 * K0 + 1e-9)


def test_extreme_inputs_do_not_break_the_bounds():
    p = AdaptiveParams()
    s = adaptive.make_state(p)
    for err, twist in [(1e12, -1e12), (-1e12, 1e12), (1e300, 1e300), (-1e300, 0.0)]:
        for _ in range(50):
            step(s, np.full(6, err), np.full(6, twist))
            assert np.all(np.isfinite(s.f_adapt)) and np.all(np.isfinite(s.k_adapt))
            assert np.all(np.abs(s.f_adapt) <= np.array(p.f_max))
            assert np.all(K0 + s.k_adapt >= 0.5 * K0 - 1e-9)
            assert np.all(K0 + s.k_adapt <= np.array(p.k_max) + 1e-9)


def test_zero_error_forgets_with_a_two_second_time_constant():
    p = AdaptiveParams()
    s = adaptive.make_state(p)
    f0 = 0.9 * np.array(p.f_max) * np.array([1, -1, 1, -1, 1, -1])
    k0 = np.array([1000.0, -500.0, 1400.0, 80.0, -25.0, 50.0])
    s.f_adapt[:] = f0
    s.k_adapt[:] = k0
    prev_f, prev_k = np.abs(f0), np.abs(k0)
    for _ in range(2000):  # 2 s at 1 kHz
        step(s, np.zeros(6), np.zeros(6))
        assert np.all(np.abs(s.f_adapt) < prev_f) and np.all(np.abs(s.k_adapt) < prev_k)
        prev_f, prev_k = np.abs(s.f_adapt), np.abs(s.k_adapt)
    # No overshoot through zero, and e^-1 of the start after one time constant.
    assert np.all(np.sign(s.f_adapt) == np.sign(f0))
    assert np.all(np.sign(s.k_adapt) == np.sign(k0))
    np.testing.assert_allclose(s.f_adapt / f0, math.exp(-1.0), rtol=0.01)
    np.testing.assert_allclose(s.k_adapt / k0, math.exp(-1.0), rtol=0.01)
    for _ in range(20000):
        step(s, np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(s.f_adapt, 0.0, atol=1e-3 * np.max(np.abs(f0)))
    np.testing.assert_allclose(s.k_adapt, 0.0, atol=1e-3 * np.max(np.abs(k0)))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_persistent_error_grows_an_opposing_feed_forward_and_stiffens(sign):
    s = adaptive.make_state(AdaptiveParams())
    # 1 mm on the translations, 0.01 rad on the rotations (the docstring's reference).
    err = sign * np.array([1e-3, 1e-3, 1e-3, 1e-2, 1e-2, 1e-2])
    history = []
    for _ in range(1000):
        out_k, out_w = step(s, err, np.zeros(6))
        history.append((s.f_adapt.copy(), s.k_adapt.copy()))
    f_hist = np.array([h[0] for h in history])
    k_hist = np.array([h[1] for h in history])
    # The feed-forward opposes the error: w_ff - F has the sign of -err.
    assert np.all(np.sign(out_w - W_FF) == -np.sign(err))
    assert np.all(np.diff(np.abs(f_hist), axis=0) > 0)  # grows monotonically
    # ... about 2 N in the first second on the translations, less the forgetting: the
    # solution of dF/dt = 2 N/s - F / 2 s is 4 (1 - e^-0.5) N. (The rotations: see the
    # test below.)
    np.testing.assert_allclose(np.abs(s.f_adapt[:3]), 4.0 * (1 - math.exp(-0.5)), rtol=0.02)
    assert np.all(np.abs(s.f_adapt[3:]) > 0.4)
    # The axis stiffens, whatever the error's sign (eps * e > 0).
    assert np.all(np.diff(k_hist, axis=0) > 0)
    assert np.all(out_k > K0)
    np.testing.assert_allclose(s.k_adapt, np.array([500.0] * 3 + [20.0] * 3), rtol=0.25)


def test_rotational_feed_forward_grows_at_the_documented_1_nm_per_second():
    s = adaptive.make_state(AdaptiveParams())
    err = np.array([0.0, 0.0, 0.0, 1e-2, 1e-2, 1e-2])
    for _ in range(100):  # 0.1 s: forgetting is negligible (< 3 %)
        step(s, err, np.zeros(6))
    np.testing.assert_allclose(s.f_adapt[3:], 0.1, rtol=0.05)


def test_twist_towards_the_set_point_softens_but_not_below_half():
    s = adaptive.make_state(AdaptiveParams())
    err = np.array([1e-3] * 3 + [1e-2] * 3)
    twist = np.array([-1.0] * 3 + [-10.0] * 3)  # moving back fast: eps * e < 0
    for _ in range(20000):
        out_k, _ = step(s, err, twist)
    np.testing.assert_allclose(out_k, 0.5 * K0)


def test_zero_target_stiffness_resets_that_axis_at_once():
    p = AdaptiveParams()
    s = adaptive.make_state(p)
    for _ in range(500):
        step(s, np.full(6, 2e-3), np.zeros(6))
    assert np.all(s.f_adapt > 0) and np.all(s.k_adapt > 0)
    f_before, k_before = s.f_adapt.copy(), s.k_adapt.copy()
    k_target = K0.copy()
    k_target[2] = 0.0  # z force-controlled by the state machine
    out_k, out_w = step(s, np.full(6, 2e-3), np.zeros(6), k_target=k_target)
    assert s.f_adapt[2] == 0.0 and s.k_adapt[2] == 0.0
    assert out_k[2] == K0[2] and out_w[2] == W_FF[2]  # the axis is passed through unchanged
    others = [0, 1, 3, 4, 5]
    assert np.all(s.f_adapt[others] > f_before[others])
    assert np.all(s.k_adapt[others] > k_before[others])
    # A zero *filtered* stiffness (base) gates the same way.
    k_base = K0.copy()
    k_base[4] = 0.0
    step(s, np.full(6, 2e-3), np.zeros(6), k0=k_base, k_target=K0)
    assert s.f_adapt[4] == 0.0 and s.k_adapt[4] == 0.0


@pytest.mark.parametrize(
    "field", ["alpha", "beta", "gamma_f", "gamma_k", "kappa", "rate_f", "rate_k", "f_max", "k_max"]
)
def test_bad_params_raise_naming_the_field(field):
    with pytest.raises(ValueError, match=field):
        AdaptiveParams(**{field: [1.0] * 5})
    with pytest.raises(ValueError, match=field):
        AdaptiveParams(**{field: [1.0] * 5 + [-1.0]})


def test_adaptive_controller_resists_a_persistent_offset_more_than_the_fixed_one():
    """q is held 2 mm off the set-point along x (a constant external offset)."""
    kin = PandaKinematics(0.070)
    q = HOME_Q_RAD.copy()
    pos, rot = kin.fk(q)
    fixed = CartesianImpedanceController(ControllerConfig())
    adapt = CartesianImpedanceController(ControllerConfig(name="adaptive", adaptive=True))
    norms = {"fixed": [], "adaptive": []}
    for name, ctrl in (("fixed", fixed), ("adaptive", adapt)):
        ctrl.reset(q)
        ctrl.set_target(
            SetPoint(
                pos_m=pos + np.array([0.002, 0.0, 0.0]),
                rot=rot,
                stiffness=np.array(ControllerConfig().stiffness),
            )
        )
        for _ in range(1500):
            norms[name].append(np.linalg.norm(ctrl.compute(q, np.zeros(7), np.zeros(7), 0.0)))
    fixed_n, adapt_n = np.array(norms["fixed"]), np.array(norms["adaptive"])
    # After the 20 ms filter transient the fixed controller's output is constant ...
    assert np.ptp(fixed_n[500:]) < 1e-9
    # ... while the adaptive one keeps growing and ends well above it.
    assert np.all(np.diff(adapt_n[200:]) > 0)
    assert adapt_n[-1] > 1.8 * fixed_n[-1]
    assert adapt.state.adapt.f_adapt[0] < 0.0  # x - x_d = -2 mm: F pushes towards +x
    assert adapt.state.adapt.k_adapt[0] > 0.0
    # Its tcp force along x points to the set-point (+x) and is larger.
    jac = kin.jacobian(q)
    jpinv_t = np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(6), jac)
    fx_fixed = (jpinv_t @ fixed.state.tau_prev)[0]
    fx_adapt = (jpinv_t @ adapt.state.tau_prev)[0]
    assert fx_fixed == pytest.approx(1500.0 * 0.002, rel=0.02)
    assert fx_adapt > 1.8 * fx_fixed
