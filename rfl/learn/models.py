"""Actor-critic networks for PPO (paper §V-B, §V-C, Fig. 4) as plain torch modules.

Two models share one interface, so that the learner treats both alike:

- :class:`RecurrentActorCritic` (§V-C, Fig. 4): an MLP encoder, one LSTM shared by the actor
  and the critic, an actor head (the mean of a diagonal Gaussian) and a critic head (the
  value);
- :class:`VisionActorCritic` (§V-B): the CNN of Wu et al. 2017 on an 84x84x3 camera image,
  concatenated with a latent of the robot state, then separate actor and critic fully
  connected layers; feed-forward, its recurrent state is the empty tuple.

Interface (``B`` batch, ``T`` time, ``A`` action dims, ``S`` the recurrent state):

- ``initial_state(batch) -> S``: zeros; for the LSTM ``(h, c)``, each ``(B, lstm_hidden)``.
- ``step(obs, state, episode_start=None) -> (mean (B, A), log_std (B, A), value (B,), state)``:
  one policy step for rollouts, under ``torch.no_grad`` (one forward, no TorchRL module
  machinery: TorchRL's ``LSTMModule`` path cost ~3 ms per step here, more than the physics).
  ``episode_start`` (B,) bool marks the rows whose ``obs`` is the first of a new episode:
  their state is reset to zeros before the forward.
- ``evaluate_sequence(obs (T, B, ...), initial_state, episode_starts (T, B)) ->
  (mean (T, B, A), log_std (T, B, A), values (T, B))``: the learner's forward with autograd,
  resetting the state where ``episode_starts`` is true; equal to calling ``step`` one time
  step after another (tested to 1e-6).

Privileged critic (``model.privileged_critic``, off by default; not in the paper): the last
``privileged_dim`` entries of the observation vector (the recurrent model's ``obs``, the
vision model's ``state``) are simulator-only facts (the hidden hole pose, see
:data:`rfl.learn.observations.PRIVILEGED_DIM`). Only the critic head reads them, next to the
shared trunk's features; the encoder, the LSTM and the actor never do, so the policy stays
deployable on a robot that cannot know them (asymmetric actor-critic, Pinto et al. 2018).
The critic's gradient still trains the shared trunk.

Initialisation (Fig. 4 caption): (semi-)orthogonal weights with gain sqrt(2) everywhere,
the LSTM's too (per gate block), biases zero; the actor's last layer zero (weights and
bias), so the initial mean action is exactly 0 and training starts from the plain
controller (Silver et al. 2018); the critic's last layer gain 1.

Action distribution: an *unbounded* diagonal Gaussian ``N(mean, exp(log_std)^2)`` with a
state-independent, learnable ``log_std``. The environment clips the action to [-1, 1]
before scaling it (:meth:`rfl.residual.base.ResidualMode.scaled`). The buffer stores
the raw (unclipped) sample and PPO's ratio uses :func:`log_prob` of that raw sample: the clip
is a fixed, deterministic map applied by the env after sampling, so the policy-gradient
estimate over the raw sample is unbiased, and the ratio new/old compares the same quantity
on both sides. (A tanh squash would need a Jacobian correction and push probability mass
to the saturated ends; the zero mean start and ``log_std = -1.6`` (std 0.2,
:data:`DEFAULT_INIT_LOG_STD`) keep almost all samples inside [-1, 1] anyway.)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping
from typing import Any

import torch
from torch import Tensor, nn

from rfl.errors import ConfigError
from rfl.learn.normalization import ObservationNorm

HIDDEN_GAIN = math.sqrt(2.0)
"""Orthogonal-init gain of every hidden layer (Fig. 4 caption)."""

CRITIC_OUT_GAIN = 1.0
"""Orthogonal-init gain of the critic's output layer."""

PIXELS_KEY = "pixels"
"""Key of the camera image in a :class:`VisionActorCritic` observation: uint8 (..., H, W, 3)."""

STATE_KEY = "state"
"""Key of the robot-state vector in a :class:`VisionActorCritic` observation: (..., D)."""

_LOG_2PI = math.log(2.0 * math.pi)

Obs = Tensor | Mapping[str, Tensor]
"""An observation batch: a float tensor (recurrent model) or a mapping (vision model)."""

State = tuple[Tensor, ...]
"""A recurrent state: ``(h, c)``, each (B, H), for the LSTM; ``()`` for feed-forward."""


# ----------------------------------------------------------------------------------------
# Gaussian helpers
# ----------------------------------------------------------------------------------------


DEFAULT_INIT_LOG_STD = -1.6
"""Initial log std of every action dim: std e^-1.6 = 0.2 of the [-1, 1] action range
(``model.init_log_std``)."""


def sample_action(mean: Tensor, log_std: Tensor, generator: torch.Generator) -> Tensor:
    """A sample of ``N(mean, exp(log_std)^2)`` drawn with ``generator`` (no global RNG).

    Args:
        mean: (..., A).
        log_std: broadcastable to ``mean``.
        generator: the explicit RNG (on ``mean``'s device).

    Returns:
        (..., A), the raw sample; the env clips it to [-1, 1]. Store this raw sample.
    """
    return mean + log_std.exp() * standard_noise(mean, generator)


def standard_noise(like: Tensor, generator: torch.Generator) -> Tensor:
    """``N(0, 1)`` draws of ``like``'s shape, dtype and device from ``generator``."""
    return torch.randn(like.shape, generator=generator, dtype=like.dtype, device=like.device)


class HeldNoise:
    """Exploration noise that is drawn every ``hold_steps`` policy steps and held between.

    With ``hold_steps`` 1 (the default) every step draws afresh, exactly as
    :func:`sample_action` (the same draws from the same generator). With more, the policy's
    offset from its mean stays the same for ``hold_steps`` steps (``hold_steps`` x 25 ms), so
    that exploration moves a residual such as a joint position offset for long enough to
    change where the peg searches, rather than dithering about the controller's path. This
    is generalized state-dependent exploration (gSDE, Raffin et al. 2022) with constant
    features, resampled every ``hold_steps`` steps (stable-baselines3's
    ``sde_sample_freq``); as there, PPO keeps each step's Gaussian log-probability.
    Measured on (joint_feedback, position), 10 steps did not help: the training curricula
    fell (``results/learning_ablation/README.md``).

    Args:
        hold_steps: policy steps a draw is held (>= 1; ``model.noise_hold_steps``).
        generator: the episode's explicit RNG.
    """

    def __init__(self, hold_steps: int, generator: torch.Generator) -> None:
        if hold_steps < 1:
            raise ConfigError("model.noise_hold_steps", f"must be >= 1, got {hold_steps}")
        self.hold_steps, self.generator = int(hold_steps), generator
        self._steps = 0
        self._noise: Tensor | None = None

    def sample(self, mean: Tensor, log_std: Tensor) -> Tensor:
        """The raw action of this step, (..., A): ``mean + exp(log_std) * noise``."""
        if self._noise is None or self._steps % self.hold_steps == 0:
            self._noise = standard_noise(mean, self.generator)
        self._steps += 1
        return mean + log_std.exp() * self._noise


def log_prob(mean: Tensor, log_std: Tensor, action: Tensor) -> Tensor:
    """Log-density of ``action`` under the diagonal Gaussian, summed over the last dim.

    Args:
        mean, log_std, action: (..., A), broadcastable.

    Returns:
        (...,) log-probabilities (nats).
    """
    z = (action - mean) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - 0.5 * _LOG_2PI).sum(-1)


def entropy(log_std: Tensor) -> Tensor:
    """Entropy of the diagonal Gaussian, summed over the last dim: (..., A) -> (...,)."""
    return (log_std + 0.5 * (1.0 + _LOG_2PI)).sum(-1)


# ----------------------------------------------------------------------------------------
# Initialisation
# ----------------------------------------------------------------------------------------


def _init_layer(layer: nn.Linear | nn.Conv2d, gain: float) -> nn.Module:
    """(Semi-)orthogonal weight with ``gain`` (gain 0: all zeros), zero bias."""
    if gain == 0.0:
        nn.init.zeros_(layer.weight)
    else:
        nn.init.orthogonal_(layer.weight, gain=gain)
    if layer.bias is not None:
        nn.init.zeros_(layer.bias)
    return layer


def _init_lstm(lstm: nn.LSTM, gain: float) -> None:
    """Orthogonal weights per gate block (i, f, g, o) with ``gain``; zero biases."""
    for name, param in lstm.named_parameters():
        if name.startswith("weight"):
            for block in param.data.chunk(4, dim=0):
                nn.init.orthogonal_(block, gain=gain)
        else:
            nn.init.zeros_(param)


def _check_positive(key: str, value: int) -> None:
    if not isinstance(value, int) or value <= 0:
        raise ConfigError(key, f"must be a positive integer, got {value!r}")


# ----------------------------------------------------------------------------------------
# Base class
# ----------------------------------------------------------------------------------------


class ActorCritic(nn.Module):
    """Common interface of the actor-critic models (see the module docstring).

    Subclasses define ``actor_log_std`` (A,), ``critic_head`` (the module that turns the
    trunk's features into the value: the only part trained during the critic warm-up),
    ``initial_state``, ``step`` and ``evaluate_sequence``.
    """

    action_dim: int
    actor_log_std: nn.Parameter
    critic_head: nn.Module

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

    def _log_std_like(self, mean: Tensor) -> Tensor:
        return self.actor_log_std.expand_as(mean)


def _check_privileged(key: str, total: int, privileged_dim: int) -> int:
    """The policy's share of an observation of ``total`` entries; raises ConfigError."""
    if not isinstance(privileged_dim, int) or not 0 <= privileged_dim < total:
        raise ConfigError(
            "model.privileged_critic",
            f"{privileged_dim!r} privileged entries do not fit in {key}={total}",
        )
    return total - privileged_dim


def _critic_input(features: Tensor, obs: Tensor, policy_dim: int) -> Tensor:
    """``features`` (..., F), with the privileged tail ``obs[..., policy_dim:]`` appended."""
    if obs.shape[-1] == policy_dim:
        return features
    return torch.cat([features, obs[..., policy_dim:].to(features.dtype)], dim=-1)


# ----------------------------------------------------------------------------------------
# Recurrent model (§V-C, Fig. 4)
# ----------------------------------------------------------------------------------------


class RecurrentActorCritic(ActorCritic):
    """MLP encoder -> LSTM shared by actor and critic -> actor and critic heads (Fig. 4).

    Layers (tanh activations: bounded features whatever the wrench's magnitude)::

        obs (obs_dim) -> Linear(hidden) -> tanh -> LSTM(lstm_hidden) -> h
        actor:  h -> Linear(hidden) -> tanh -> Linear(action_dim)  [zero init] = mean
        critic: h -> Linear(hidden) -> tanh -> Linear(1)           [gain 1]    = value

    With ``privileged_dim`` P > 0 the encoder reads ``obs[..., :D - P]`` and the critic head
    ``concat(h, obs[..., D - P:])`` (see the module docstring).

    Args:
        obs_dim: observation size D (privileged entries included).
        action_dim: action size A.
        hidden: width of the encoder and of each head's hidden layer.
        lstm_hidden: LSTM state size H.
        init_log_std: initial (state-independent) log standard deviation of every action dim.
        privileged_dim: P, the trailing critic-only entries of ``obs`` (0: none).
        normalize_observations: normalise ``obs`` by running statistics first
            (:class:`rfl.learn.normalization.ObservationNorm`, ``model.obs_norm``).
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden: int = 64,
        lstm_hidden: int = 64,
        init_log_std: float = DEFAULT_INIT_LOG_STD,
        privileged_dim: int = 0,
        normalize_observations: bool = False,
    ) -> None:
        super().__init__()
        for key, value in (
            ("model.obs_dim", obs_dim),
            ("model.action_dim", action_dim),
            ("model.hidden", hidden),
            ("model.lstm_hidden", lstm_hidden),
        ):
            _check_positive(key, value)
        if not math.isfinite(init_log_std):
            raise ConfigError("model.init_log_std", f"must be finite, got {init_log_std!r}")
        self.obs_dim = obs_dim
        self.policy_dim = _check_privileged("model.obs_dim", obs_dim, privileged_dim)
        self.action_dim = action_dim
        self.lstm_hidden = lstm_hidden
        self.encoder = nn.Sequential(
            _init_layer(nn.Linear(self.policy_dim, hidden), HIDDEN_GAIN), nn.Tanh()
        )
        self.lstm = nn.LSTM(hidden, lstm_hidden)
        _init_lstm(self.lstm, HIDDEN_GAIN)
        self.actor_head = nn.Sequential(
            _init_layer(nn.Linear(lstm_hidden, hidden), HIDDEN_GAIN),
            nn.Tanh(),
            _init_layer(nn.Linear(hidden, action_dim), 0.0),
        )
        self.critic_head = nn.Sequential(
            _init_layer(nn.Linear(lstm_hidden + privileged_dim, hidden), HIDDEN_GAIN),
            nn.Tanh(),
            _init_layer(nn.Linear(hidden, 1), CRITIC_OUT_GAIN),
        )
        self.actor_log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)))
        self.obs_norm = ObservationNorm(obs_dim, normalize_observations)

    def initial_state(self, batch: int) -> State:
        """Zero ``(h, c)``, each (batch, lstm_hidden), on the model's device and dtype."""
        w = self.lstm.weight_hh_l0
        zeros = torch.zeros(batch, self.lstm_hidden, dtype=w.dtype, device=w.device)
        return (zeros, zeros.clone())

    @staticmethod
    def _reset(state: State, start: Tensor | None) -> State:
        if start is None:
            return state
        keep = ~start.to(torch.bool).unsqueeze(-1)
        return tuple(torch.where(keep, s, torch.zeros_like(s)) for s in state)

    def _heads(self, features: Tensor, obs: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        mean = self.actor_head(features)
        value = self.critic_head(_critic_input(features, obs, self.policy_dim)).squeeze(-1)
        return mean, self._log_std_like(mean), value

    @torch.no_grad()
    def step(
        self, obs: Tensor, state: State, episode_start: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor, State]:
        """One policy step (rollouts; no autograd).

        Args:
            obs: (B, obs_dim).
            state: ``(h, c)``, each (B, lstm_hidden), after the previous step.
            episode_start: (B,) bool, true where ``obs`` starts a new episode (the state is
                reset to zeros first); None: no resets.

        Returns:
            mean (B, A), log_std (B, A), value (B,), new state ``(h, c)``.
        """
        obs = self.obs_norm(obs)
        h, c = self._reset(state, episode_start)
        lstm = self.lstm
        # One LSTM cell on nn.LSTM's own weights: ~25 us against ~85 us for nn.LSTM's
        # sequence call at batch 1 (same math; equal to evaluate_sequence to ~1e-7).
        h1, c1 = torch.lstm_cell(
            self.encoder(obs[..., : self.policy_dim]),
            (h, c),
            lstm.weight_ih_l0,
            lstm.weight_hh_l0,
            lstm.bias_ih_l0,
            lstm.bias_hh_l0,
        )
        mean, log_std, value = self._heads(h1, obs)
        # An expanded view of a parameter keeps requires_grad even under no_grad: detach.
        return mean, log_std.detach(), value, (h1, c1)

    def evaluate_sequence(
        self, obs: Tensor, initial_state: State, episode_starts: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """The learner's forward over sequences (with autograd).

        The LSTM runs in one call over each stretch of time without a reset in any column,
        so a batch without resets costs one LSTM call; the state is zeroed at each reset.

        Args:
            obs: (T, B, obs_dim).
            initial_state: ``(h, c)``, each (B, lstm_hidden): the state before ``obs[0]``.
            episode_starts: (T, B) bool, true where ``obs[t]`` starts a new episode.

        Returns:
            mean (T, B, A), log_std (T, B, A), values (T, B).
        """
        obs = self.obs_norm(obs)
        T = obs.shape[0]
        starts = episode_starts.to(torch.bool)
        x = self.encoder(obs[..., : self.policy_dim])
        h, c = initial_state
        # Segment boundaries: t = 0 and every t > 0 where some column resets.
        cuts = [0, *(1 + torch.nonzero(starts[1:].any(dim=1)).flatten()).tolist(), T]
        outs: list[Tensor] = []
        for t0, t1 in itertools.pairwise(cuts):
            if t1 <= t0:
                continue
            h, c = self._reset((h, c), starts[t0])
            out, (h1, c1) = self.lstm(x[t0:t1], (h.unsqueeze(0), c.unsqueeze(0)))
            h, c = h1[0], c1[0]
            outs.append(out)
        features = torch.cat(outs, dim=0)
        return self._heads(features, obs)


# ----------------------------------------------------------------------------------------
# Vision model (§V-B)
# ----------------------------------------------------------------------------------------


class VisionActorCritic(ActorCritic):
    """CNN on the camera image + latent of the robot state -> actor and critic FC layers.

    Layers::

        pixels uint8 (H, W, 3) / 255 -> permute to (3, H, W)
          -> Conv(32, 8x8, stride 4) -> ReLU -> Conv(64, 4x4, stride 2) -> ReLU
          -> Conv(32, 3x3, stride 1) -> ReLU -> flatten                    (Wu et al. 2017)
        state (state_dim) -> Linear(latent) -> tanh -> Linear(latent) -> tanh
        z = concat(cnn, state latent)
        actor:  z -> Linear(hidden) -> ReLU -> Linear(action_dim)  [zero init] = mean
        critic: z -> Linear(hidden) -> ReLU -> Linear(1)           [gain 1]    = value

    The trunk (CNN + state latent) is shared by the actor and the critic; the model is
    feed-forward, its recurrent state is ``()`` and ``episode_starts`` is ignored.

    Observations are mappings with :data:`PIXELS_KEY` (uint8, (..., H, W, 3), channels
    last) and :data:`STATE_KEY` (float, (..., state_dim)): a dict or a ``TensorDict``.

    Args:
        state_dim: robot-state size (e.g. tcp position 3 + Euler angles 3 + wrench 6).
        action_dim: action size A.
        image_shape: (H, W, C) of the camera image.
        latent: size of the robot-state latent.
        hidden: width of the actor's and the critic's hidden FC layer.
        init_log_std: initial log standard deviation of every action dim.
        privileged_dim: P, the trailing critic-only entries of ``state`` (0: none); the
            state latent reads the first ``state_dim - P``, the critic head ``concat(z, rest)``.
        normalize_observations: normalise ``state`` by running statistics first (pixels are
            scaled to [0, 1] in any case).
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        image_shape: tuple[int, int, int] = (84, 84, 3),
        latent: int = 64,
        hidden: int = 256,
        init_log_std: float = DEFAULT_INIT_LOG_STD,
        privileged_dim: int = 0,
        normalize_observations: bool = False,
    ) -> None:
        super().__init__()
        for key, value in (
            ("model.state_dim", state_dim),
            ("model.action_dim", action_dim),
            ("model.latent", latent),
            ("model.hidden", hidden),
        ):
            _check_positive(key, value)
        if len(image_shape) != 3 or any(int(s) <= 0 for s in image_shape):
            raise ConfigError("model.image_shape", f"must be (H, W, C) > 0, got {image_shape!r}")
        if not math.isfinite(init_log_std):
            raise ConfigError("model.init_log_std", f"must be finite, got {init_log_std!r}")
        self.state_dim = state_dim
        self.policy_dim = _check_privileged("model.state_dim", state_dim, privileged_dim)
        self.action_dim = action_dim
        self.image_shape = tuple(int(s) for s in image_shape)
        height, width, channels = self.image_shape
        self.cnn = nn.Sequential(
            _init_layer(nn.Conv2d(channels, 32, 8, stride=4), HIDDEN_GAIN),
            nn.ReLU(),
            _init_layer(nn.Conv2d(32, 64, 4, stride=2), HIDDEN_GAIN),
            nn.ReLU(),
            _init_layer(nn.Conv2d(64, 32, 3, stride=1), HIDDEN_GAIN),
            nn.ReLU(),
            nn.Flatten(),
        )
        try:
            with torch.no_grad():
                cnn_out = self.cnn(torch.zeros(1, channels, height, width)).shape[-1]
        except RuntimeError as err:  # a kernel larger than its input
            raise ConfigError(
                "model.image_shape", f"too small for the CNN: {image_shape!r}"
            ) from err
        self.cnn_out = int(cnn_out)
        self.state_encoder = nn.Sequential(
            _init_layer(nn.Linear(self.policy_dim, latent), HIDDEN_GAIN),
            nn.Tanh(),
            _init_layer(nn.Linear(latent, latent), HIDDEN_GAIN),
            nn.Tanh(),
        )
        trunk_out = self.cnn_out + latent
        self.actor_head = nn.Sequential(
            _init_layer(nn.Linear(trunk_out, hidden), HIDDEN_GAIN),
            nn.ReLU(),
            _init_layer(nn.Linear(hidden, action_dim), 0.0),
        )
        self.critic_head = nn.Sequential(
            _init_layer(nn.Linear(trunk_out + privileged_dim, hidden), HIDDEN_GAIN),
            nn.ReLU(),
            _init_layer(nn.Linear(hidden, 1), CRITIC_OUT_GAIN),
        )
        self.actor_log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)))
        self.obs_norm = ObservationNorm(state_dim, normalize_observations)

    def initial_state(self, batch: int) -> State:
        """The empty tuple: the model has no recurrent state."""
        return ()

    def _forward(self, obs: Mapping[str, Any]) -> tuple[Tensor, Tensor, Tensor]:
        """Any leading batch dims (...): pixels (..., H, W, C), state (..., D)."""
        pixels = obs[PIXELS_KEY]
        state = obs[STATE_KEY]
        lead = pixels.shape[:-3]
        if tuple(pixels.shape[-3:]) != self.image_shape:
            raise ValueError(f"pixels must end in {self.image_shape}, got {tuple(pixels.shape)}")
        dtype = self.actor_log_std.dtype
        img = pixels.reshape(-1, *self.image_shape).permute(0, 3, 1, 2).to(dtype) / 255.0
        flat_state = self.obs_norm(state.reshape(-1, state.shape[-1]).to(dtype))
        z = torch.cat([self.cnn(img), self.state_encoder(flat_state[:, : self.policy_dim])], dim=-1)
        mean = self.actor_head(z).reshape(*lead, self.action_dim)
        value = self.critic_head(_critic_input(z, flat_state, self.policy_dim)).reshape(*lead)
        return mean, self._log_std_like(mean), value

    @torch.no_grad()
    def step(
        self, obs: Mapping[str, Tensor], state: State = (), episode_start: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor, State]:
        """One policy step: pixels (B, H, W, C) uint8, state (B, D) -> mean, log_std (B, A),
        value (B,), ``()``."""
        mean, log_std, value = self._forward(obs)
        return mean, log_std.detach(), value, ()

    def evaluate_sequence(
        self, obs: Mapping[str, Tensor], initial_state: State, episode_starts: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """pixels (T, B, H, W, C), state (T, B, D) -> mean, log_std (T, B, A), values (T, B)."""
        return self._forward(obs)
