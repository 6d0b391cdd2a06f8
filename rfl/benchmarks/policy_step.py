"""One rollout policy step: the plain module against TorchRL's module paths (``policy_step``).

The composed config's actor-critic (``python -m rfl.run``'s defaults: the recurrent model,
residual=hybrid, 14 action dims), one set of weights, batch 1, one torch thread, no
autograd. Each path takes an observation (1, D) and the recurrent state after the previous
step and returns an exploratory action, its log-probability, the value and the new state:

- ``policy_step_us_plain``: what rollouts run, ``model.step`` (one LSTM cell on
  ``nn.LSTM``'s weights) then :class:`~rfl.learn.gaussian.HeldNoise` and
  :func:`~rfl.learn.gaussian.log_prob`;
- ``policy_step_us_torchrl``: the learner's TorchRL modules
  (:func:`rfl.learn.modules.actor_value_operator`: an ``ActorValueOperator`` with a
  ``ProbabilisticActor``) called on a ``TensorDict`` per step, the state carried under
  ``("next", "recurrent_state_*")``;
- ``policy_step_us_lstm_module``: the same with TorchRL's own ``LSTMModule`` as the
  recurrence (a batch-first ``nn.LSTM`` sharing the model's LSTM parameters), as a TorchRL
  user would compose it;
- ``policy_step_us_kernel``: what rollouts of the recurrent model run, the numba kernel
  (:mod:`rfl.learn.policy_kernel`) with the same noise draws and log-probability;
  ``policy_step_kernel_ratio``: its time over the plain path's;
  ``policy_step_kernel_max_abs_diff``: the largest difference of its mean actions, values
  and states from the plain path's on the same observations (float32 rounding);
- ``policy_step_torchrl_ratio``, ``policy_step_lstm_module_ratio``: each over the plain path;
- ``policy_step_us_plain_batch4``: the plain path on the observations of 4 environments at
  once (batch 4), the one forward a worker with several environments would make;
  ``policy_step_batch4_per_env_ratio``: its cost per environment over the batch-1 step;
  ``policy_step_batch4_bit_identical``: 1 where every row of the batch-4 outputs (mean,
  value, state) equals the batch-1 step on that row's observations bit for bit, else 0
  (whether such a worker could keep a run's results exactly).

Before timing, all three paths give the model's mean action and value on the same
observations (the deterministic actions to 1e-6; a check, not a figure). Timings are the
CPU time of the timing thread (other processes on a shared machine disturb it less than the
wall clock), interleave the paths and keep each path's best of :data:`REPEATS` runs of
:data:`STEPS` steps.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch
from omegaconf import DictConfig
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import Tensor, nn
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import LSTMModule

from rfl.cores import TORCH_THREADS

STEPS = 500
"""Policy steps per timed run."""
REPEATS = 15
"""Timed runs per path (the best is kept: the least disturbed by other processes)."""
BATCH = 4
"""Environments in the batched plain step (``policy_step_us_plain_batch4``)."""


def _lstm_module_policy(model, operator) -> TensorDictSequential:
    """Encoder -> TorchRL ``LSTMModule`` -> the operator's actor and value heads."""
    from rfl.learn.modules import HIDDEN_KEY, IS_INIT_KEY, OBSERVATION_KEY, RECURRENT_STATE_KEYS

    lstm = nn.LSTM(model.lstm.input_size, model.lstm.hidden_size, batch_first=True)
    for name in ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"):
        setattr(lstm, name, getattr(model.lstm, name))  # the model's own parameters
    h_key, c_key = RECURRENT_STATE_KEYS
    recurrence = LSTMModule(
        lstm=lstm,
        in_keys=["embedding", h_key, c_key, IS_INIT_KEY],
        out_keys=[HIDDEN_KEY, ("next", h_key), ("next", c_key)],
    )
    policy_dim = model.policy_dim

    def embed(obs: Tensor) -> Tensor:
        return model.encoder(model.obs_norm(obs)[..., :policy_dim])

    encoder = TensorDictModule(embed, in_keys=[OBSERVATION_KEY], out_keys=["embedding"])
    copy = TensorDictModule(lambda h: h, in_keys=[HIDDEN_KEY], out_keys=["critic_hidden"])
    return TensorDictSequential(
        encoder, recurrence, copy, operator.get_policy_head(), operator.get_value_head()
    )


def policy_step(cfg: DictConfig) -> dict[str, float]:
    """The figures of the module docstring for the composed config ``cfg``."""
    from rfl.learn.gaussian import HeldNoise, log_prob
    from rfl.learn.models import RecurrentActorCritic, make_model
    from rfl.learn.modules import (
        ACTION_KEY,
        IS_INIT_KEY,
        LOG_PROB_KEY,
        OBSERVATION_KEY,
        RECURRENT_STATE_KEYS,
        VALUE_KEY,
        actor_value_operator,
    )
    from rfl.learn.policy_kernel import MODE_SAMPLE, PolicyKernel

    threads = torch.get_num_threads()
    torch.set_num_threads(TORCH_THREADS)
    model = make_model(cfg, len(cfg.residual.scale))
    if not isinstance(model, RecurrentActorCritic):
        raise ValueError("policy_step measures the recurrent model (observation=proprio)")
    model.eval()
    with torch.no_grad():  # a policy that is not all zero
        nn.init.normal_(model.actor_head[2].weight, std=0.1)
    operator = actor_value_operator(model)
    lstm_policy = _lstm_module_policy(model, operator)
    obs = torch.randn(STEPS, 1, model.obs_dim, generator=torch.Generator().manual_seed(0))
    lstm_shape = (1, 1, model.lstm_hidden)  # LSTMModule's (B, layers, H)

    obs4 = torch.randn(STEPS, BATCH, model.obs_dim, generator=torch.Generator().manual_seed(2))

    def plain_path(observations: Tensor) -> Callable[[], Tensor]:
        """The rollout's plain step over ``observations`` (STEPS, B, D), batch B."""
        batch = observations.shape[1]

        def run() -> Tensor:
            noise = HeldNoise(batch, torch.Generator().manual_seed(1))
            state = model.initial_state(batch)
            for t in range(STEPS):
                mean, log_std, value, state = model.step(observations[t], state)
                action = noise.sample(mean, log_std)
                log_prob(mean, log_std, action)
            return value

        return run

    def modules(policy, shape: tuple[int, ...]) -> Callable[[], Tensor]:
        def run() -> Tensor:
            state = {key: torch.zeros(shape) for key in RECURRENT_STATE_KEYS}
            is_init = torch.ones(1, 1, dtype=torch.bool)
            for t in range(STEPS):
                td = TensorDict(
                    {OBSERVATION_KEY: obs[t], IS_INIT_KEY: is_init, **state}, batch_size=[1]
                )
                td = policy(td)
                td.get(ACTION_KEY), td.get(LOG_PROB_KEY)
                state = {key: td.get(("next", key)) for key in RECURRENT_STATE_KEYS}
                is_init = torch.zeros(1, 1, dtype=torch.bool)
            return td.get(VALUE_KEY)

        return run

    kernel = PolicyKernel(model)
    obs_rows = obs[:, 0].numpy()

    def kernel_path() -> float:
        """The rollout's kernel step over ``obs``: noise draw, step, log-probability."""
        noise = HeldNoise(1, torch.Generator().manual_seed(1))
        like = torch.zeros(1, model.action_dim)
        state = kernel.initial_state()
        action = np.empty(model.action_dim, np.float32)
        for t in range(STEPS):
            _, value = kernel.step(
                obs_rows[t], state, noise.draw(like)[0].numpy(), MODE_SAMPLE, action
            )
        return value

    paths = {
        "plain": plain_path(obs),
        "kernel": kernel_path,
        "plain_batch": plain_path(obs4),
        "torchrl": modules(operator, (1, model.lstm_hidden)),
        "lstm_module": modules(lstm_policy, lstm_shape),
    }
    try:
        with torch.no_grad():
            _check_same_outputs(model, operator, lstm_policy, obs[:20], lstm_shape)
            identical = _batch_rows_identical(model, obs4[:50])
            kernel_diff = _kernel_max_abs_diff(model, kernel, obs[:50])
            with set_exploration_type(ExplorationType.RANDOM):
                best = {name: float("inf") for name in paths}
                for run in paths.values():  # warm-up
                    run()
                for _ in range(REPEATS):
                    for name, run in paths.items():
                        t0 = time.thread_time()
                        run()
                        best[name] = min(best[name], time.thread_time() - t0)
    finally:
        torch.set_num_threads(threads)
    us = {name: seconds / STEPS * 1e6 for name, seconds in best.items()}
    return {
        "policy_step_us_plain": us["plain"],
        "policy_step_us_torchrl": us["torchrl"],
        "policy_step_us_lstm_module": us["lstm_module"],
        "policy_step_us_kernel": us["kernel"],
        "policy_step_kernel_ratio": us["kernel"] / us["plain"],
        "policy_step_kernel_max_abs_diff": kernel_diff,
        "policy_step_torchrl_ratio": us["torchrl"] / us["plain"],
        "policy_step_lstm_module_ratio": us["lstm_module"] / us["plain"],
        "policy_step_us_plain_batch4": us["plain_batch"],
        "policy_step_batch4_per_env_ratio": us["plain_batch"] / BATCH / us["plain"],
        "policy_step_batch4_bit_identical": float(identical),
    }


def _kernel_max_abs_diff(model, kernel, obs: Tensor) -> float:
    """Largest |kernel - model.step| of the mean action, value and (h, c) over obs (T, 1, D)."""
    from rfl.learn.policy_kernel import MODE_MEAN

    state, kernel_state = model.initial_state(1), kernel.initial_state()
    no_noise = np.zeros(model.action_dim, np.float32)
    action = np.empty(model.action_dim, np.float32)
    worst = 0.0
    for t in range(obs.shape[0]):
        mean, _, value, state = model.step(obs[t], state)
        _, kernel_value = kernel.step(obs[t, 0].numpy(), kernel_state, no_noise, MODE_MEAN, action)
        worst = max(
            worst,
            float(np.abs(action - mean[0].numpy()).max()),
            abs(kernel_value - float(value[0])),
            *(
                float(np.abs(k - s[0].numpy()).max())
                for k, s in zip(kernel_state, state, strict=True)
            ),
        )
    return worst


def _batch_rows_identical(model, obs: Tensor) -> bool:
    """Whether ``model.step`` on obs (T, B, D) gives, in every row, the batch-1 outputs of
    that row's observations bit for bit (mean, value and state, over T steps)."""
    batch = obs.shape[1]
    state = model.initial_state(batch)
    rows = [model.initial_state(1) for _ in range(batch)]
    for t in range(obs.shape[0]):
        mean, _, value, state = model.step(obs[t], state)
        for b in range(batch):
            mean_b, _, value_b, rows[b] = model.step(obs[t, b : b + 1], rows[b])
            same = torch.equal(mean[b : b + 1], mean_b) and torch.equal(value[b : b + 1], value_b)
            if not same or not all(
                torch.equal(s[b : b + 1], r) for s, r in zip(state, rows[b], strict=True)
            ):
                return False
    return True


def _check_same_outputs(model, operator, lstm_policy, obs: Tensor, lstm_shape) -> None:
    """The three paths' mean actions and values on ``obs`` (T, 1, D) agree (to 1e-6)."""
    from rfl.learn.modules import (
        IS_INIT_KEY,
        LOC_KEY,
        OBSERVATION_KEY,
        RECURRENT_STATE_KEYS,
        VALUE_KEY,
    )

    state = model.initial_state(1)
    shapes = {"torchrl": (1, model.lstm_hidden), "lstm_module": lstm_shape}
    policies = {"torchrl": operator, "lstm_module": lstm_policy}
    carried = {
        name: {key: torch.zeros(shape) for key in RECURRENT_STATE_KEYS}
        for name, shape in shapes.items()
    }
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for t in range(obs.shape[0]):
            mean, _, value, state = model.step(obs[t], state)
            for name, policy in policies.items():
                td = TensorDict(
                    {
                        OBSERVATION_KEY: obs[t],
                        IS_INIT_KEY: torch.full((1, 1), t == 0),
                        **carried[name],
                    },
                    batch_size=[1],
                )
                td = policy(td)
                carried[name] = {k: td.get(("next", k)) for k in RECURRENT_STATE_KEYS}
                for got, want in ((td.get(LOC_KEY), mean), (td.get(VALUE_KEY)[..., 0], value)):
                    if not torch.allclose(got, want, atol=1e-6, rtol=0):
                        raise AssertionError(f"the {name} path differs from model.step at {t}")
