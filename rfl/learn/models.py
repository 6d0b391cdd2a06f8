"""Actor-critic networks for PPO (paper §V-B, §V-C, Fig. 4): the plain torch models.

Two models share one interface, so that the learner treats both alike:

- :class:`~rfl.learn.recurrent.RecurrentActorCritic` (§V-C, Fig. 4): an MLP encoder, one
  LSTM shared by the actor and the critic, an actor head (the mean of a diagonal Gaussian)
  and a critic head (the value);
- :class:`~rfl.learn.vision.VisionActorCritic` (§V-B): the CNN of Wu et al. 2017 on an
  84x84x3 camera image, concatenated with a latent of the robot state, then separate actor
  and critic fully connected layers; feed-forward, its recurrent state is the empty tuple.

The model owns the weights. Rollouts call its lean ``step`` (one forward, no TensorDict);
the learner calls the TorchRL modules of :mod:`rfl.learn.modules`, which wrap the same
submodules (one set of weights, the same outputs: tested).

Interface (``B`` batch, ``T`` time, ``A`` action dims, ``S`` the recurrent state):

- ``initial_state(batch) -> S``: zeros; for the LSTM ``(h, c)``, each ``(B, lstm_hidden)``.
- ``step(obs, state, episode_start=None) -> (mean (B, A), log_std (B, A), value (B,), state)``:
  one policy step for rollouts, under ``torch.inference_mode``. ``episode_start`` (B,) bool marks
  the rows whose ``obs`` is the first of a new episode: their state is reset to zeros first.
- ``evaluate_sequence(obs (T, B, ...), initial_state, episode_starts (T, B)) ->
  (mean (T, B, A), log_std (T, B, A), values (T, B))``: the forward with autograd, resetting
  the state where ``episode_starts`` is true; equal to calling ``step`` one time step after
  another (tested to 1e-6).
- ``actor_head``, ``critic_head``, ``actor_log_std``, ``obs_norm``: the parts the TorchRL
  modules wrap; the trunk is ``trunk_step`` / ``trunk_sequence`` (recurrent) or ``trunk``
  (vision).

Privileged critic (``model.privileged_critic``, off by default; not in the paper): the last
``privileged_dim`` entries of the observation vector (the recurrent model's ``obs``, the
vision model's ``state``) are simulator-only facts (the hidden hole pose, see
:data:`rfl.learn.observations.PRIVILEGED_DIM`). Only the critic head reads them, next to the
shared trunk's features; the encoder, the LSTM and the actor never do, so the policy stays
deployable on a robot that cannot know them (asymmetric actor-critic, Pinto et al. 2018).
The critic's gradient still trains the shared trunk.

The action distribution and exploration noise: :mod:`rfl.learn.gaussian`; initialisation:
:mod:`rfl.learn.actor_critic`.
"""

from __future__ import annotations

import torch
from omegaconf import DictConfig, OmegaConf

from rfl.learn.actor_critic import (
    CRITIC_OUT_GAIN,
    HIDDEN_GAIN,
    PIXELS_KEY,
    STATE_KEY,
    ActorCritic,
    Obs,
    State,
)
from rfl.learn.gaussian import (
    DEFAULT_INIT_LOG_STD,
    DiagonalGaussian,
    HeldNoise,
    entropy,
    log_prob,
    sample_action,
    standard_noise,
)
from rfl.learn.recurrent import RecurrentActorCritic
from rfl.learn.vision import VisionActorCritic

__all__ = [
    "CRITIC_OUT_GAIN",
    "DEFAULT_INIT_LOG_STD",
    "HIDDEN_GAIN",
    "PIXELS_KEY",
    "STATE_KEY",
    "ActorCritic",
    "DiagonalGaussian",
    "HeldNoise",
    "Obs",
    "RecurrentActorCritic",
    "State",
    "VisionActorCritic",
    "entropy",
    "log_prob",
    "make_model",
    "sample_action",
    "standard_noise",
]


def make_model(cfg: DictConfig, action_dim: int) -> ActorCritic:
    """The actor-critic of ``cfg.observation.name`` (LSTM for proprio, CNN for vision).

    Seeds torch's global RNG with ``cfg.seed`` first: the parameter initialisation is the
    only thing it draws.
    """
    from rfl.learn.observations import STATE_DIM, privileged_dim

    torch.manual_seed(int(cfg.seed))  # parameter initialisation only
    m = cfg.model
    privileged = privileged_dim(cfg)  # the critic-only tail of the state vector
    normalize = bool(OmegaConf.select(cfg, "algo.normalize_observations", default=False))
    if cfg.observation.name == "vision":
        size = int(cfg.world.camera_size_px)
        return VisionActorCritic(
            state_dim=STATE_DIM + privileged,
            action_dim=action_dim,
            image_shape=(size, size, 3),
            latent=m.latent,
            hidden=m.vision_hidden,
            init_log_std=m.init_log_std,
            privileged_dim=privileged,
            normalize_observations=normalize,
        )
    return RecurrentActorCritic(
        STATE_DIM + privileged,
        action_dim,
        hidden=m.hidden,
        lstm_hidden=m.lstm_hidden,
        init_log_std=m.init_log_std,
        privileged_dim=privileged,
        normalize_observations=normalize,
    )
