"""The recurrent actor-critic's rollout step as one numba kernel (float64, no torch per step).

A rollout asks the policy once per 40 Hz step, between control periods of the 1 kHz kernel,
which leave torch's dispatch code and data out of the CPU caches: there the ~50 torch ops of
a batch-of-one step (observation normaliser, encoder, LSTM cell, heads, sampling,
log-probability) cost about 5 us each. :func:`recurrent_step` does the same arithmetic in
one compiled call (``python -m rfl.bench --only policy_step`` times both paths step after
step; ``--only breakdown`` gives the policy's share of a training episode).

The math is :class:`~rfl.learn.recurrent.RecurrentActorCritic`'s (normalise, encoder,
LSTM cell with gates i, f, g, o, actor and critic heads) and :mod:`rfl.learn.gaussian`'s
(sample ``mean + exp(log_std) noise``, log-density), in float64 from the model's float32
weights; the action is rounded to float32, as the learner stores it. torch computes in
float32 and sums in another order, so the outputs differ from ``model.step``'s in the last
float32 digits (tested to 1e-5). Every sum runs over its inputs in index order (numba
without fastmath: no reassociation).

:class:`PolicyKernel` exports the weights (:func:`export`) when asked, at every episode
start; :meth:`PolicyKernel.for_model` is None for a model it does not cover (another model
class or layer layout, weights not float32 on the CPU), which then steps through torch.
``RFL_POLICY_KERNEL=0`` turns it off for every policy built after it.
"""

from __future__ import annotations

import math
import os

import numba
import numpy as np
import torch
from torch import nn

from rfl.learn.normalization import NORM_EPS, OBS_CLIP
from rfl.learn.recurrent import RecurrentActorCritic

ENV_SWITCH = "RFL_POLICY_KERNEL"
"""Environment variable: ``0`` makes every policy built after it step through torch."""

MODE_MEAN, MODE_SAMPLE, MODE_ZERO = 0, 1, 2
"""The action :func:`recurrent_step` takes: the mean, a sample, zeros (the model still steps)."""

_LOG_2PI = math.log(2.0 * math.pi)

# Rows of the layout: (offset into the flat parameters, rows, cols); matrices transposed
# (in, out), so each output's sum runs over the inputs in order.
(
    _NORM_MEAN,
    _NORM_STD,
    _ENC_W,
    _ENC_B,
    _W_IH,
    _W_HH,
    _B_IH,
    _B_HH,
    _ACT_W1,
    _ACT_B1,
    _ACT_W2,
    _ACT_B2,
    _CRI_W1,
    _CRI_B1,
    _CRI_W2,
    _CRI_B2,
    _LOG_STD,
) = range(17)


@numba.njit(cache=True)
def _block(params, layout, k):
    """Row ``k`` of the layout as a (rows, cols) view of ``params``."""
    offset, rows, cols = layout[k, 0], layout[k, 1], layout[k, 2]
    return params[offset : offset + rows * cols].reshape((rows, cols))


@numba.njit(cache=True)
def _affine(params, layout, w_row, b_row, x, out, activate):
    """``out = b + x @ W`` (W stored (in, out)), then tanh if ``activate``."""
    w = _block(params, layout, w_row)
    b = _block(params, layout, b_row)[0]
    for o in range(out.shape[0]):
        out[o] = 0.0
    for i in range(x.shape[0]):
        xi = x[i]
        for o in range(out.shape[0]):
            out[o] += w[i, o] * xi
    for o in range(out.shape[0]):
        out[o] = math.tanh(out[o] + b[o]) if activate else out[o] + b[o]


@numba.njit(cache=True)
def _sigmoid(x):
    return 1.0 / (1.0 + math.exp(-x))


@numba.njit(cache=True)
def recurrent_step(obs, params, layout, policy_dim, clip, h, c, noise, mode, action):
    """One policy step of the exported model; ``h``, ``c`` advance in place.

    Args:
        obs: (D,) float32, the raw observation (privileged tail last).
        params, layout: :func:`export`'s flat float64 weights and their (17, 3) layout.
        policy_dim: the actor's share of ``obs`` (D less the privileged entries).
        clip: the normalised observation's bound (0: the normaliser is off).
        h, c: (H,) float64, the LSTM state before the step; after it on return.
        noise: (A,) standard-normal draws (read with ``MODE_SAMPLE`` only).
        mode: :data:`MODE_MEAN`, :data:`MODE_SAMPLE` or :data:`MODE_ZERO`.
        action: (A,) float32, out: the raw action.

    Returns:
        (log-probability of ``action`` (nats), the critic's value).
    """
    dim = obs.shape[0]
    hidden = h.shape[0]
    z = np.empty(dim)
    mean_in = _block(params, layout, _NORM_MEAN)[0]
    std_in = _block(params, layout, _NORM_STD)[0]
    for i in range(dim):
        v = np.float64(obs[i])
        if clip > 0.0:
            v = min(max((v - mean_in[i]) / std_in[i], -clip), clip)
        z[i] = v
    x = np.empty(layout[_ENC_W, 2])
    _affine(params, layout, _ENC_W, _ENC_B, z[:policy_dim], x, True)
    gates = np.empty(4 * hidden)
    w_ih = _block(params, layout, _W_IH)
    w_hh = _block(params, layout, _W_HH)
    b_ih = _block(params, layout, _B_IH)[0]
    b_hh = _block(params, layout, _B_HH)[0]
    for g in range(4 * hidden):
        gates[g] = 0.0
    for i in range(x.shape[0]):
        xi = x[i]
        for g in range(4 * hidden):
            gates[g] += w_ih[i, g] * xi
    for j in range(hidden):
        hj = h[j]
        for g in range(4 * hidden):
            gates[g] += w_hh[j, g] * hj
    for j in range(hidden):
        in_gate = _sigmoid(gates[j] + b_ih[j] + b_hh[j])
        forget = _sigmoid(gates[hidden + j] + b_ih[hidden + j] + b_hh[hidden + j])
        cell = math.tanh(gates[2 * hidden + j] + b_ih[2 * hidden + j] + b_hh[2 * hidden + j])
        out_gate = _sigmoid(gates[3 * hidden + j] + b_ih[3 * hidden + j] + b_hh[3 * hidden + j])
        c[j] = forget * c[j] + in_gate * cell
        h[j] = out_gate * math.tanh(c[j])
    head = np.empty(layout[_ACT_W1, 2])
    mean = np.empty(action.shape[0])
    _affine(params, layout, _ACT_W1, _ACT_B1, h, head, True)
    _affine(params, layout, _ACT_W2, _ACT_B2, head, mean, False)
    critic_in = np.empty(hidden + dim - policy_dim)
    critic_in[:hidden] = h
    critic_in[hidden:] = z[policy_dim:]
    critic_hidden = np.empty(layout[_CRI_W1, 2])
    value = np.empty(1)
    _affine(params, layout, _CRI_W1, _CRI_B1, critic_in, critic_hidden, True)
    _affine(params, layout, _CRI_W2, _CRI_B2, critic_hidden, value, False)
    log_std = _block(params, layout, _LOG_STD)[0]
    log_p = 0.0
    for a in range(action.shape[0]):
        if mode == MODE_SAMPLE:
            action[a] = np.float32(mean[a] + math.exp(log_std[a]) * np.float64(noise[a]))
        elif mode == MODE_ZERO:
            action[a] = np.float32(0.0)
        else:
            action[a] = np.float32(mean[a])
        u = (np.float64(action[a]) - mean[a]) * math.exp(-log_std[a])
        log_p += -0.5 * u * u - log_std[a] - 0.5 * _LOG_2PI
    return log_p, value[0]


def _layers_are(sequence: nn.Module, kinds: tuple[type, ...]) -> bool:
    return type(sequence) is nn.Sequential and tuple(type(m) for m in sequence) == kinds


def covers(model: nn.Module) -> bool:
    """Whether :func:`recurrent_step` computes ``model``'s step (module docstring)."""
    if type(model) is not RecurrentActorCritic:
        return False
    lstm = model.lstm
    plain_lstm = lstm.num_layers == 1 and lstm.bias and not lstm.batch_first and lstm.proj_size == 0
    head_kinds = (nn.Linear, nn.Tanh, nn.Linear)
    weights = [*model.parameters(), model.obs_norm.mean, model.obs_norm.var]
    return (
        plain_lstm
        and not lstm.bidirectional
        and _layers_are(model.encoder, (nn.Linear, nn.Tanh))
        and _layers_are(model.actor_head, head_kinds)
        and _layers_are(model.critic_head, head_kinds)
        and all(w.device.type == "cpu" for w in weights)
        and all(p.dtype == torch.float32 for p in model.parameters())
    )


def export(model: RecurrentActorCritic) -> tuple[np.ndarray, np.ndarray]:
    """The model's weights as (flat float64 parameters, (17, 3) int64 layout)."""
    norm = model.obs_norm
    std = torch.sqrt(norm.var + NORM_EPS)
    lstm = model.lstm
    blocks = [
        norm.mean,
        std,
        model.encoder[0].weight.T,
        model.encoder[0].bias,
        lstm.weight_ih_l0.T,
        lstm.weight_hh_l0.T,
        lstm.bias_ih_l0,
        lstm.bias_hh_l0,
        model.actor_head[0].weight.T,
        model.actor_head[0].bias,
        model.actor_head[2].weight.T,
        model.actor_head[2].bias,
        model.critic_head[0].weight.T,
        model.critic_head[0].bias,
        model.critic_head[2].weight.T,
        model.critic_head[2].bias,
        model.actor_log_std,
    ]
    arrays = [np.atleast_2d(b.detach().to(torch.float64).numpy()) for b in blocks]
    layout = np.zeros((len(arrays), 3), np.int64)
    offset = 0
    for k, array in enumerate(arrays):
        layout[k] = (offset, *array.shape)
        offset += array.size
    params = np.concatenate([np.ascontiguousarray(a).ravel() for a in arrays])
    return params, layout


class PolicyKernel:
    """:func:`recurrent_step` over the exported weights of one model.

    Build it with :meth:`for_model` (None where the kernel does not apply); call
    :meth:`refresh` after the model's weights change (the policies do at every episode
    start).
    """

    def __init__(self, model: RecurrentActorCritic) -> None:
        self.model = model
        self.policy_dim = int(model.policy_dim)
        self.hidden = int(model.lstm_hidden)
        self.refresh()

    @classmethod
    def for_model(cls, model: nn.Module) -> PolicyKernel | None:
        """The kernel of ``model``, or None (not covered, or ``RFL_POLICY_KERNEL=0``)."""
        if os.environ.get(ENV_SWITCH, "1") == "0" or not covers(model):
            return None
        return cls(model)

    def refresh(self) -> None:
        """Export the model's current weights and normaliser statistics."""
        self.params, self.layout = export(self.model)
        self.clip = OBS_CLIP if self.model.obs_norm.enabled else 0.0

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Zero ``(h, c)``, each (H,) float64."""
        return np.zeros(self.hidden), np.zeros(self.hidden)

    def step(
        self,
        obs: np.ndarray,
        state: tuple[np.ndarray, np.ndarray],
        noise: np.ndarray,
        mode: int,
        action: np.ndarray,
    ) -> tuple[float, float]:
        """:func:`recurrent_step` with this model's weights; ``state`` advances in place."""
        h, c = state
        return recurrent_step(
            obs, self.params, self.layout, self.policy_dim, self.clip, h, c, noise, mode, action
        )
