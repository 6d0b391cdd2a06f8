"""The vision actor-critic (paper §V-B): a CNN on the hand camera and a robot-state latent.

Feed-forward: its recurrent state is the empty tuple and episode starts are ignored. The
trunk (CNN + state latent) and the heads are separate methods so that the TorchRL modules of
the learner (:mod:`rfl.learn.modules`) run the same code on the same weights.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import Tensor, nn

from rfl.checks import check_sizes
from rfl.errors import ConfigError
from rfl.learn.actor_critic import (
    CRITIC_OUT_GAIN,
    HIDDEN_GAIN,
    PIXELS_KEY,
    STATE_KEY,
    ActorCritic,
    State,
    check_log_std,
    check_privileged,
    critic_input,
    head,
    init_layer,
)
from rfl.learn.gaussian import DEFAULT_INIT_LOG_STD
from rfl.learn.normalization import ObservationNorm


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
        check_sizes(
            {
                "model.state_dim": state_dim,
                "model.action_dim": action_dim,
                "model.latent": latent,
                "model.hidden": hidden,
            }
        )
        if len(image_shape) != 3 or any(int(s) <= 0 for s in image_shape):
            raise ConfigError("model.image_shape", f"must be (H, W, C) > 0, got {image_shape!r}")
        check_log_std(init_log_std)
        self.state_dim = state_dim
        self.policy_dim = check_privileged("model.state_dim", state_dim, privileged_dim)
        self.action_dim = action_dim
        self.image_shape = tuple(int(s) for s in image_shape)
        height, width, channels = self.image_shape
        self.cnn = nn.Sequential(
            init_layer(nn.Conv2d(channels, 32, 8, stride=4), HIDDEN_GAIN),
            nn.ReLU(),
            init_layer(nn.Conv2d(32, 64, 4, stride=2), HIDDEN_GAIN),
            nn.ReLU(),
            init_layer(nn.Conv2d(64, 32, 3, stride=1), HIDDEN_GAIN),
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
            init_layer(nn.Linear(self.policy_dim, latent), HIDDEN_GAIN),
            nn.Tanh(),
            init_layer(nn.Linear(latent, latent), HIDDEN_GAIN),
            nn.Tanh(),
        )
        trunk_out = self.cnn_out + latent
        self.actor_head = head(trunk_out, hidden, action_dim, nn.ReLU, 0.0)
        self.critic_head = head(trunk_out + privileged_dim, hidden, 1, nn.ReLU, CRITIC_OUT_GAIN)
        self.actor_log_std = nn.Parameter(torch.full((action_dim,), float(init_log_std)))
        self.obs_norm = ObservationNorm(state_dim, normalize_observations)

    def initial_state(self, batch: int) -> State:
        """The empty tuple: the model has no recurrent state."""
        return ()

    def trunk(self, pixels: Tensor, state: Tensor) -> tuple[Tensor, Tensor]:
        """Any leading batch dims (...): pixels (..., H, W, C), state (..., D) -> the
        features z (..., F) and the critic input (..., F + P)."""
        lead = pixels.shape[:-3]
        if tuple(pixels.shape[-3:]) != self.image_shape:
            raise ValueError(f"pixels must end in {self.image_shape}, got {tuple(pixels.shape)}")
        dtype = self.actor_log_std.dtype
        img = pixels.reshape(-1, *self.image_shape).permute(0, 3, 1, 2).to(dtype) / 255.0
        flat_state = self.obs_norm(state.reshape(-1, state.shape[-1]).to(dtype))
        z = torch.cat([self.cnn(img), self.state_encoder(flat_state[:, : self.policy_dim])], dim=-1)
        critic_in = critic_input(z, flat_state, self.policy_dim)
        return z.reshape(*lead, z.shape[-1]), critic_in.reshape(*lead, critic_in.shape[-1])

    def _forward(self, obs: Mapping[str, Any]) -> tuple[Tensor, Tensor, Tensor]:
        z, critic_in = self.trunk(obs[PIXELS_KEY], obs[STATE_KEY])
        mean = self.actor_head(z)
        value = self.critic_head(critic_in).squeeze(-1)
        return mean, self.log_std_like(mean), value

    @torch.inference_mode()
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
