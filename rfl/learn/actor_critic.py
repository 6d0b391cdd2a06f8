"""What the actor-critic models share: the interface, the initialisation, the privileged tail.

See :mod:`rfl.learn.models` for the interface; :mod:`rfl.learn.recurrent` and
:mod:`rfl.learn.vision` for the two models.

Initialisation (Fig. 4 caption): (semi-)orthogonal weights with gain sqrt(2) everywhere,
the LSTM's too (per gate block), biases zero; the actor's last layer zero (weights and
bias), so the initial mean action is exactly 0 and training starts from the plain
controller (Silver et al. 2018); the critic's last layer gain 1.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping

import torch
from torch import Tensor, nn
from torch.nn import functional

from rfl.errors import ConfigError

HIDDEN_GAIN = math.sqrt(2.0)
"""Orthogonal-init gain of every hidden layer (Fig. 4 caption)."""

CRITIC_OUT_GAIN = 1.0
"""Orthogonal-init gain of the critic's output layer."""

PIXELS_KEY = "pixels"
"""Key of the camera image in a vision observation: uint8 (..., H, W, 3)."""

STATE_KEY = "state"
"""Key of the robot-state vector in a vision observation: (..., D)."""

Obs = Tensor | Mapping[str, Tensor]
"""An observation batch: a float tensor (recurrent model) or a mapping (vision model)."""

State = tuple[Tensor, ...]
"""A recurrent state: ``(h, c)``, each (B, H), for the LSTM; ``()`` for feed-forward."""


def init_layer(layer: nn.Linear | nn.Conv2d, gain: float) -> nn.Module:
    """(Semi-)orthogonal weight with ``gain`` (gain 0: all zeros), zero bias."""
    if gain == 0.0:
        nn.init.zeros_(layer.weight)
    else:
        nn.init.orthogonal_(layer.weight, gain=gain)
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)
    return layer


def head(in_dim: int, hidden: int, out_dim: int, activation: type[nn.Module], gain: float):
    """``Linear(in_dim, hidden) -> activation -> Linear(hidden, out_dim)``, the hidden layer
    at :data:`HIDDEN_GAIN`, the output layer at ``gain`` (0: the actor's zero start)."""
    return nn.Sequential(
        init_layer(nn.Linear(in_dim, hidden), HIDDEN_GAIN),
        activation(),
        init_layer(nn.Linear(hidden, out_dim), gain),
    )


_PLAIN_OPS = {
    nn.Linear: lambda layer, x: functional.linear(x, layer.weight, layer.bias),
    nn.Tanh: lambda layer, x: torch.tanh(x),
    nn.ReLU: lambda layer, x: functional.relu(x),
}
"""The op each layer type's ``forward`` runs (torch's own definitions)."""


def plain_forward(module: nn.Module, x: Tensor) -> Tensor:
    """``module(x)`` without ``nn.Module``'s call machinery: the same ops, bit for bit.

    A ``Sequential`` runs its layers in order; ``Linear``, ``Tanh`` and ``ReLU`` run their
    functional op; any other module is called as usual. Forward hooks do not run. At batch
    one this halves a layer's cost (a Linear + Tanh: about 7 us against 16 us on a 2-core
    AMD EPYC).
    """
    if type(module) is nn.Sequential:
        for layer in module:
            x = plain_forward(layer, x)
        return x
    op = _PLAIN_OPS.get(type(module))
    return module(x) if op is None else op(module, x)


def init_lstm(lstm: nn.LSTM, gain: float) -> None:
    """Orthogonal weights per gate block (i, f, g, o) with ``gain``; zero biases."""
    for name, param in lstm.named_parameters():
        if name.startswith("weight"):
            for block in param.data.chunk(4, dim=0):
                nn.init.orthogonal_(block, gain=gain)
        else:
            nn.init.zeros_(param)


def check_log_std(init_log_std: float) -> None:
    """Raise ConfigError unless the initial log std is finite."""
    if not math.isfinite(init_log_std):
        raise ConfigError("model.init_log_std", f"must be finite, got {init_log_std!r}")


def check_privileged(key: str, total: int, privileged_dim: int) -> int:
    """The policy's share of an observation of ``total`` entries; raises ConfigError."""
    if not isinstance(privileged_dim, int) or not 0 <= privileged_dim < total:
        raise ConfigError(
            "model.privileged_critic",
            f"{privileged_dim!r} privileged entries do not fit in {key}={total}",
        )
    return total - privileged_dim


def critic_input(features: Tensor, obs: Tensor, policy_dim: int) -> Tensor:
    """``features`` (..., F), with the privileged tail ``obs[..., policy_dim:]`` appended."""
    if obs.shape[-1] == policy_dim:
        return features
    return torch.cat([features, obs[..., policy_dim:].to(features.dtype)], dim=-1)


class ActorCritic(nn.Module):
    """Common interface of the actor-critic models (see :mod:`rfl.learn.models`).

    Subclasses define ``actor_head`` (features -> mean), ``critic_head`` (critic features
    -> value (..., 1): the only part trained during the critic warm-up), ``actor_log_std``
    (A,), ``obs_norm``, ``initial_state``, ``step`` and ``evaluate_sequence``.
    """

    action_dim: int
    actor_head: nn.Module
    critic_head: nn.Module
    actor_log_std: nn.Parameter

    def initial_state(self, batch: int) -> State:  # pragma: no cover - abstract
        raise NotImplementedError

    def step(
        self, obs: Obs, state: State, episode_start: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor, State]:  # pragma: no cover - abstract
        raise NotImplementedError

    def evaluate_sequence(
        self, obs: Obs, initial_state: State, episode_starts: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:  # pragma: no cover - abstract
        raise NotImplementedError

    def critic_head_parameters(self) -> Iterator[nn.Parameter]:
        """Parameters trained while the actor is frozen (critic warm-up)."""
        return self.critic_head.parameters()

    def log_std_like(self, mean: Tensor) -> Tensor:
        """``actor_log_std`` expanded to ``mean``'s shape (..., A)."""
        return self.actor_log_std.expand_as(mean)
