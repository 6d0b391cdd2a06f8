"""The learner's batch: training episodes as one time-first TensorDict, with TorchRL's GAE.

One episode per column, padded to the longest (layout: :mod:`rfl.learn.ppo`). Each episode's
``values`` are the rollout's ``V(o_t)``; ``("next", "state_value")`` is ``V(o_{t+1})``
within the episode and, at its last step, its final value (the bootstrap of a truncated
episode; unused after a termination).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from rfl.learn.loss import MASK_KEY
from rfl.learn.modules import (
    ACTION_KEY,
    IS_INIT_KEY,
    LOG_PROB_KEY,
    OBSERVATION_KEY,
    PIXELS_KEY,
    VALUE_KEY,
)
from rfl.learn.ppo import PPOConfig, advantage_module
from rfl.learn.rollout import EpisodeData


def episode_batch(episodes: list[EpisodeData], ppo: PPOConfig, pixels: bool) -> TensorDict:
    """The learner's (T, B) TensorDict, one episode per column padded to the longest
    (:mod:`rfl.learn.ppo`), with TorchRL's GAE computed on it."""
    horizon = max(e.policy_steps for e in episodes)
    n = len(episodes)
    dim = episodes[0].actions.shape[1]
    obs = torch.zeros(horizon, n, episodes[0].obs.shape[1])
    actions = torch.zeros(horizon, n, dim)
    log_probs = torch.zeros(horizon, n)
    rewards = torch.zeros(horizon, n)
    values = torch.zeros(horizon, n)
    next_values = torch.zeros(horizon, n)
    dones = torch.zeros(horizon, n, dtype=torch.bool)
    truncated = torch.zeros(horizon, n, dtype=torch.bool)
    mask = torch.zeros(horizon, n, dtype=torch.bool)
    pix = None
    if pixels:
        pix = torch.zeros((horizon, n, *episodes[0].pixels.shape[1:]), dtype=torch.uint8)
    for b, e in enumerate(episodes):
        t = e.policy_steps
        obs[:t, b] = torch.from_numpy(e.obs)
        actions[:t, b] = torch.from_numpy(e.actions)
        log_probs[:t, b] = torch.from_numpy(e.log_probs)
        rewards[:t, b] = torch.from_numpy(e.rewards)
        values[:t, b] = torch.from_numpy(e.values)
        next_values[: t - 1, b] = values[1:t, b]
        next_values[t - 1, b] = e.final_value
        # Padding steps after the end are "done" so that no advantage flows back into them.
        dones[t - 1 :, b] = True
        truncated[t - 1, b] = e.truncated
        mask[:t, b] = True
        if pix is not None:
            pix[:t, b] = torch.from_numpy(e.pixels)
    starts = torch.zeros(horizon, n, dtype=torch.bool)
    starts[0] = True
    batch = TensorDict(
        {
            OBSERVATION_KEY: obs,
            IS_INIT_KEY: starts.unsqueeze(-1),
            ACTION_KEY: actions,
            LOG_PROB_KEY: log_probs,
            VALUE_KEY: values.unsqueeze(-1),
            MASK_KEY: mask,
            "next": {
                "reward": rewards.unsqueeze(-1),
                "done": dones.unsqueeze(-1),
                "terminated": (dones & ~truncated).unsqueeze(-1),
                "truncated": truncated.unsqueeze(-1),
                VALUE_KEY: next_values.unsqueeze(-1),
            },
        },
        batch_size=(horizon, n),
    )
    if pix is not None:
        batch.set(PIXELS_KEY, pix)
    return advantage_module(ppo.gamma, ppo.gae_lambda)(batch)
