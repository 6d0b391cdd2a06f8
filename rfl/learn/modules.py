"""The actor-critic as TorchRL modules: a shared trunk, a probabilistic actor, a value head.

:func:`actor_value_operator` wraps a plain model (:mod:`rfl.learn.models`) in TorchRL's
:class:`~torchrl.modules.ActorValueOperator`: the trunk (encoder + LSTM, or CNN + state
latent) is the common operator, a :class:`~torchrl.modules.ProbabilisticActor` over
:class:`~rfl.learn.gaussian.DiagonalGaussian` the policy head, a
:class:`~torchrl.modules.ValueOperator` the value head. The modules hold the model's own
submodules: one set of weights for the rollout's lean ``model.step`` and the TorchRL path.

The learner hands ``operator.get_policy_operator()`` (trunk + actor) and
``operator.get_value_head()`` (the critic head alone, reading the trunk's output that the
actor's pass left in the tensordict) to :class:`~torchrl.objectives.ClipPPOLoss`, the
composition TorchRL documents for a shared trunk: one pass through the LSTM per minibatch,
one graph, so the trunk's gradient is the sum of both heads' as in a single forward.

Layouts. The trunk module runs in one of two modes, chosen by the tensordict's batch dims:

- sequences ``(T, B)``, **time first** (the learner's batches: one whole episode per column,
  :data:`IS_INIT_KEY` true at each episode's first step): the LSTM runs over each stretch
  of time without a reset, as :meth:`RecurrentActorCritic.trunk_sequence`. Time first
  because that is ``nn.LSTM``'s layout and the layout of the former hand-written learner,
  whose reductions the PPO loss repeats in the same order (bit-identical training);
- one step ``(B,)`` (rollouts): reads the state before the step from
  :data:`RECURRENT_STATE_KEYS` (zeros if absent) and writes the state after it under
  ``("next", key)``, TorchRL's convention for recurrent policies.

Why not TorchRL's ``LSTMModule``: it needs a batch-first ``nn.LSTM`` and time as the last
batch dim, splits and pads trajectories at ``is_init``, and its step mode is the slow path
measured by ``python -m rfl.bench --only policy_step`` (:mod:`rfl.benchmarks.policy_step`).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import Tensor, nn
from torchrl.envs.utils import ExplorationType
from torchrl.modules import ActorValueOperator, ProbabilisticActor, ValueOperator

from rfl.learn.actor_critic import ActorCritic
from rfl.learn.gaussian import DiagonalGaussian
from rfl.learn.recurrent import RecurrentActorCritic
from rfl.learn.vision import VisionActorCritic

OBSERVATION_KEY = "observation"
"""The state vector (T, B, D) or (B, D) float32 (:mod:`rfl.learn.observations`)."""
PIXELS_KEY = "pixels"
"""The hand camera image (..., 84, 84, 3) uint8 (vision only)."""
IS_INIT_KEY = "is_init"
"""(..., 1) bool: the step is an episode's first (the recurrent state restarts from zeros)."""
RECURRENT_STATE_KEYS = ("recurrent_state_h", "recurrent_state_c")
"""The LSTM state ``(h, c)`` before a step, each (B, H); ``("next", key)`` after it."""
HIDDEN_KEY = "hidden"
"""The trunk's features (..., H) that the actor head reads."""
CRITIC_HIDDEN_KEY = "critic_hidden"
"""The critic head's input (..., H + P): the features and the privileged tail, if any."""
LOC_KEY, LOG_STD_KEY = "loc", "log_std"
"""The Gaussian's parameters (..., A)."""
ACTION_KEY = "action"
"""The raw (unclipped) action (..., A)."""
LOG_PROB_KEY = "action_log_prob"
"""Its log-probability (...) under the rollout policy."""
VALUE_KEY = "state_value"
"""The critic's value (..., 1)."""


class RecurrentTrunk(TensorDictModuleBase):
    """The recurrent model's encoder + LSTM (see the module docstring for the two modes).

    Its parameters are the model's ``encoder`` and ``lstm`` (and the ``obs_norm`` buffers);
    it runs the model's :meth:`~RecurrentActorCritic.trunk_sequence` and
    :meth:`~RecurrentActorCritic.trunk_step`.
    """

    def __init__(self, model: RecurrentActorCritic) -> None:
        super().__init__()
        self.in_keys = [OBSERVATION_KEY, IS_INIT_KEY, *RECURRENT_STATE_KEYS]
        self.out_keys = [
            HIDDEN_KEY,
            CRITIC_HIDDEN_KEY,
            *(("next", key) for key in RECURRENT_STATE_KEYS),
        ]
        self.encoder, self.lstm, self.obs_norm = model.encoder, model.lstm, model.obs_norm
        # Bound methods, not submodules: the heads' parameters stay out of this module's.
        self._sequence: Callable = model.trunk_sequence
        self._step: Callable = model.trunk_step
        self._initial_state: Callable = model.initial_state

    def _state(self, td: TensorDictBase, batch: int) -> tuple[Tensor, Tensor]:
        h, c = (td.get(key, None) for key in RECURRENT_STATE_KEYS)
        if h is None or c is None:
            return self._initial_state(batch)
        return h, c

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get(OBSERVATION_KEY)
        is_init = td.get(IS_INIT_KEY, None)
        starts = None if is_init is None else is_init.squeeze(-1)
        if td.batch_dims == 2:  # (T, B), time first
            h, c = self._state(td[0], td.batch_size[1])
            if starts is None:
                starts = torch.zeros(td.batch_size, dtype=torch.bool, device=obs.device)
            features, critic_in, _ = self._sequence(obs, (h, c), starts)
        elif td.batch_dims == 1:
            features, critic_in, (h, c) = self._step(obs, self._state(td, td.batch_size[0]), starts)
            for key, value in zip(RECURRENT_STATE_KEYS, (h, c), strict=True):
                td.set(("next", key), value)
        else:
            raise ValueError(f"expected (T, B) or (B,) batch dims, got {tuple(td.batch_size)}")
        td.set(HIDDEN_KEY, features)
        td.set(CRITIC_HIDDEN_KEY, critic_in)
        return td


class VisionTrunk(TensorDictModuleBase):
    """The vision model's CNN + state latent (feed-forward: any batch dims)."""

    def __init__(self, model: VisionActorCritic) -> None:
        super().__init__()
        self.in_keys = [PIXELS_KEY, OBSERVATION_KEY]
        self.out_keys = [HIDDEN_KEY, CRITIC_HIDDEN_KEY]
        self.cnn, self.state_encoder, self.obs_norm = (
            model.cnn,
            model.state_encoder,
            model.obs_norm,
        )
        self._trunk: Callable = model.trunk

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        features, critic_in = self._trunk(td.get(PIXELS_KEY), td.get(OBSERVATION_KEY))
        td.set(HIDDEN_KEY, features)
        td.set(CRITIC_HIDDEN_KEY, critic_in)
        return td


class ActorHead(nn.Module):
    """features (..., H) -> (mean (..., A), log_std (..., A)): the model's ``actor_head``
    and its state-independent ``actor_log_std``."""

    def __init__(self, model: ActorCritic) -> None:
        super().__init__()
        self.head = model.actor_head
        self.log_std = model.actor_log_std

    def forward(self, features: Tensor) -> tuple[Tensor, Tensor]:
        mean = self.head(features)
        return mean, self.log_std.expand_as(mean)


def actor_value_operator(model: ActorCritic) -> ActorValueOperator:
    """TorchRL's ``ActorValueOperator`` over ``model``'s own submodules.

    Returns:
        The operator: its common operator the trunk (:class:`RecurrentTrunk` or
        :class:`VisionTrunk`), its policy a ``ProbabilisticActor`` writing
        :data:`ACTION_KEY` (a random sample, or the mean under
        ``ExplorationType.DETERMINISTIC``) and :data:`LOG_PROB_KEY`, its value head a
        ``ValueOperator`` writing :data:`VALUE_KEY` (..., 1).
    """
    if isinstance(model, RecurrentActorCritic):
        trunk: TensorDictModuleBase = RecurrentTrunk(model)
    elif isinstance(model, VisionActorCritic):
        trunk = VisionTrunk(model)
    else:
        raise TypeError(f"no TorchRL trunk for {type(model).__name__}")
    actor = ProbabilisticActor(
        TensorDictModule(ActorHead(model), in_keys=[HIDDEN_KEY], out_keys=[LOC_KEY, LOG_STD_KEY]),
        in_keys=[LOC_KEY, LOG_STD_KEY],
        out_keys=[ACTION_KEY],
        distribution_class=DiagonalGaussian,
        return_log_prob=True,
        log_prob_key=LOG_PROB_KEY,
        default_interaction_type=ExplorationType.RANDOM,
    )
    value = ValueOperator(model.critic_head, in_keys=[CRITIC_HIDDEN_KEY], out_keys=[VALUE_KEY])
    return ActorValueOperator(trunk, actor, value)
