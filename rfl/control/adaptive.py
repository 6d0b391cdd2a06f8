"""Adaptive Cartesian impedance (Johannsmeier et al., ICRA 2019, after Yang et al. 2011).

Per Cartesian axis i (x, y, z, rx, ry, rz of the tcp, world frame), at every 1 ms step,
with the pose error e and the tcp twist de = J dq of :mod:`rfl.control.impedance`::

    eps_i   = de_i + kappa_i e_i                                   # sliding variable
    F_i(t)  = F_i(t-T) + sat_dF( alpha_i (eps_i - gamma_F,i F_i(t-T)) )
    dK_i(t) = dK_i(t-T) + sat_dK( beta_i (eps_i e_i - gamma_K,i dK_i(t-T)) )
    F_i in [-F_max,i, F_max,i];  K0_i + dK_i in [K0_i / 2, K_max,i]

and the controller applies ``w_i = -(K0_i + dK_i) e_i - D_i de_i + w_ff,i - F_i``.
``F`` is a learnt feed-forward wrench that cancels a persistent error (an integral action
with forgetting ``gamma_F``); ``dK`` stiffens an axis while its error persists and relaxes
through the forgetting factor ``gamma_K``. ``sat`` bounds the change per step (the
adaptation rates). Axes whose set-point stiffness is zero are force-controlled by the
state machine: they do not adapt, and forget what they had adapted. The numbers
below are chosen so that a 1 mm (0.01 rad) persistent error adds about 2 N (1 Nm) per
second and 500 N/m (20 Nm/rad) per second, and both forget with a 2 s time constant.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass, field

import numba
import numpy as np

from rfl.checks import check_stiffness, check_vector

AdaptiveState = namedtuple(
    "AdaptiveState",
    [
        "alpha",
        "beta",
        "gamma_f",
        "gamma_k",
        "kappa",
        "rate_f",
        "rate_k",
        "f_max",
        "k_max",
        "f_adapt",
        "k_adapt",
    ],
)


def _six(translation: float, rotation: float) -> list[float]:
    return [translation] * 3 + [rotation] * 3


@dataclass
class AdaptiveParams:
    """Adaptation gains, each shape (6,): three translational then three rotational axes.

    The schema of ``controller.adaptation`` (:class:`rfl.control.impedance.ControllerConfig`);
    ``__post_init__`` checks its ranges.

    Attributes:
        alpha: feed-forward adaptation gain, N/(m/s) (Nm/(rad/s)) per step.
        beta: stiffness adaptation gain, N/m per (m^2/s) (Nm/rad per rad^2/s) per step.
        gamma_f: forgetting factor of the feed-forward, in units of 1/alpha.
        gamma_k: forgetting factor of the stiffness, in units of 1/beta.
        kappa: weight of the error in the sliding variable, 1/s.
        rate_f: largest feed-forward change per step, N (Nm).
        rate_k: largest stiffness change per step, N/m (Nm/rad).
        f_max: bound of the adapted feed-forward, N (Nm).
        k_max: bound of the total stiffness, N/m (Nm/rad).
    """

    alpha: list[float] = field(default_factory=lambda: _six(0.1, 0.005))
    beta: list[float] = field(default_factory=lambda: _six(2.5e4, 10.0))
    gamma_f: list[float] = field(default_factory=lambda: _six(5e-3, 0.1))
    gamma_k: list[float] = field(default_factory=lambda: _six(2e-8, 5e-5))
    kappa: list[float] = field(default_factory=lambda: _six(20.0, 20.0))
    rate_f: list[float] = field(default_factory=lambda: _six(0.005, 0.001))
    rate_k: list[float] = field(default_factory=lambda: _six(1.0, 0.05))
    f_max: list[float] = field(default_factory=lambda: _six(10.0, 1.0))
    k_max: list[float] = field(default_factory=lambda: _six(3000.0, 150.0))

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            check_vector(f"controller.adaptation.{name}", getattr(self, name), 6)
        check_stiffness("controller.adaptation.k_max", self.k_max)


def make_state(params: AdaptiveParams | None) -> AdaptiveState:
    """Arrays of the adaptive law (all zeros when ``params`` is None: no adaptation)."""
    p = params or AdaptiveParams()
    gains = {name: np.asarray(getattr(p, name), float).copy() for name in p.__dataclass_fields__}
    return AdaptiveState(**gains, f_adapt=np.zeros(6), k_adapt=np.zeros(6))


def reset_state(state: AdaptiveState) -> None:
    """Forget everything adapted."""
    state.f_adapt[:] = 0.0
    state.k_adapt[:] = 0.0


@numba.njit(cache=True)
def _saturate(value, bound):
    return min(max(value, -bound), bound)


@numba.njit(cache=True)
def adapt_step(a, err, twist, target_stiffness, base_stiffness, out_stiffness, out_wrench):
    """One step of the law: update ``a`` and write the adapted stiffness and wrench (6,).

    ``base_stiffness`` is the (filtered) K0; ``target_stiffness`` the set-point's, which
    gates the adaptation: an axis the state machine made force-controlled (target
    stiffness 0) forgets what it adapted at once. ``out_stiffness`` and ``out_wrench`` come
    in holding K0 and w_ff.
    """
    for i in range(6):
        k0 = base_stiffness[i]
        if target_stiffness[i] <= 0.0 or k0 <= 0.0:
            a.f_adapt[i] = 0.0
            a.k_adapt[i] = 0.0
            continue
        eps = twist[i] + a.kappa[i] * err[i]
        df = a.alpha[i] * (eps - a.gamma_f[i] * a.f_adapt[i])
        a.f_adapt[i] = _saturate(a.f_adapt[i] + _saturate(df, a.rate_f[i]), a.f_max[i])
        dk = a.beta[i] * (eps * err[i] - a.gamma_k[i] * a.k_adapt[i])
        k = a.k_adapt[i] + _saturate(dk, a.rate_k[i])
        a.k_adapt[i] = min(max(k, -0.5 * k0), a.k_max[i] - k0)
        out_stiffness[i] = k0 + a.k_adapt[i]
        out_wrench[i] -= a.f_adapt[i]
