"""Observation and return normalisation as in the paper's PPO (Kostrikov's ``VecNormalize``).

The paper trains with Kostrikov's pytorch-a2c-ppo-acktr, whose ``make_vec_envs`` wraps every
environment with vector observations in OpenAI baselines' ``VecNormalize``:

- observations: ``clip((o - mean) / sqrt(var + 1e-8), -10, 10)`` with a running mean and
  variance (:class:`ObservationNorm`, ``algo.normalize_observations``);
- rewards: divided by the running standard deviation of the discounted return
  ``R_t = gamma R_{t-1} + r_t`` (reset at every episode start) and clipped to +-10
  (:class:`ReturnNorm`, ``algo.normalize_returns``);
- evaluation uses the training statistics, frozen.

Both keep baselines' ``RunningMeanStd``: exact moments over all samples so far (float64,
initial mean 0, variance 1, count 1e-4), merged batch by batch (Chan et al.'s parallel
algorithm).

Where rfl differs (an rfl choice, listed in ``docs/deviations.md``): ``VecNormalize`` updates
its statistics at every environment step; here the episodes of a PPO update run in parallel
worker processes with one frozen copy of the model, so the observation statistics are
updated once per PPO update, after it, from the raw observations of that update's training
episodes. Every episode of an update is then normalised with the statistics the update
replays it with, so PPO's ratio starts at exactly 1. Returns are normalised episode by
episode as each training episode arrives (its discounted returns enter the statistics, then
its rewards are scaled). Evaluation episodes never touch either.

Why not TorchRL's ``VecNorm``/``VecNormV2``: they are transforms on TorchRL environment steps
with exponentially decayed moments (``decay=0.9999``) shared across collector processes;
rfl's rollouts do not step a TorchRL environment (:mod:`rfl.learn.rollout`), and the
statistics must stay fixed over an update's episodes for the ratio above.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

OBS_CLIP = 10.0
"""Normalised observations are clipped to +-this (``VecNormalize``'s ``clipob``)."""
REWARD_CLIP = 10.0
"""Normalised rewards are clipped to +-this (``VecNormalize``'s ``cliprew``)."""
NORM_EPS = 1e-8
"""Added to the variance before the square root (``VecNormalize``'s ``epsilon``)."""
INITIAL_COUNT = 1e-4
"""Initial sample count of the running moments (baselines' ``RunningMeanStd``)."""


def merge_moments(
    mean: Tensor, var: Tensor, count: Tensor, batch: Tensor
) -> tuple[Tensor, Tensor, Tensor]:
    """Running moments ``(mean, var, count)`` merged with a batch of samples.

    Args:
        mean, var: (...) float64, the moments so far (population variance).
        count: () float64, the samples so far.
        batch: (N, ...) samples.

    Returns:
        The new ``(mean, var, count)``; unchanged if ``N == 0``.
    """
    x = batch.to(torch.float64)
    n = x.shape[0]
    if n == 0:
        return mean, var, count
    batch_mean = x.mean(dim=0)
    batch_var = x.var(dim=0, unbiased=False)
    delta = batch_mean - mean
    total = count + n
    new_mean = mean + delta * n / total
    m2 = var * count + batch_var * n + delta.pow(2) * count * n / total
    return new_mean, m2 / total, total


class ObservationNorm(nn.Module):
    """``clip((obs - mean) / sqrt(var + 1e-8), -10, 10)`` over the last dim, or the identity.

    The statistics are buffers, so they travel with the model's ``state_dict``: to the
    rollout workers, into checkpoints and the final policy file, to ``policy=checkpoint``.

    Args:
        dim: D, the observation size.
        enabled: False: the identity (statistics kept at their initial values).
    """

    def __init__(self, dim: int, enabled: bool = True) -> None:
        super().__init__()
        self.enabled = bool(enabled)
        self.register_buffer("mean", torch.zeros(dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(INITIAL_COUNT, dtype=torch.float64))

    def forward(self, obs: Tensor) -> Tensor:
        """(..., D) -> (..., D) in ``obs``'s dtype."""
        if not self.enabled:
            return obs
        z = (obs.to(torch.float64) - self.mean) / torch.sqrt(self.var + NORM_EPS)
        return z.clamp(-OBS_CLIP, OBS_CLIP).to(obs.dtype)

    @torch.no_grad()
    def update(self, samples: Tensor) -> None:
        """Merge (N, D) raw observations into the statistics (no-op if disabled)."""
        if not self.enabled:
            return
        mean, var, count = merge_moments(self.mean, self.var, self.count, samples)
        self.mean.copy_(mean)
        self.var.copy_(var)
        self.count.copy_(count)


class ReturnNorm:
    """Rewards scaled by the running std of the discounted return (or left as they are).

    Args:
        gamma: the discount of the return whose spread is tracked (``algo.gamma``).
        enabled: False: :meth:`scale_episode` returns the rewards unchanged.
    """

    def __init__(self, gamma: float, enabled: bool = True) -> None:
        self.gamma = float(gamma)
        self.enabled = bool(enabled)
        self.mean = torch.zeros((), dtype=torch.float64)
        self.var = torch.ones((), dtype=torch.float64)
        self.count = torch.tensor(INITIAL_COUNT, dtype=torch.float64)

    def discounted_returns(self, rewards: np.ndarray) -> np.ndarray:
        """(T,) ``R_t = gamma R_{t-1} + r_t`` from ``R_{-1} = 0`` (float64)."""
        out = np.empty(len(rewards), dtype=np.float64)
        running = 0.0
        for t, r in enumerate(np.asarray(rewards, dtype=np.float64)):
            running = running * self.gamma + r
            out[t] = running
        return out

    def scale_episode(self, rewards: np.ndarray) -> np.ndarray:
        """One training episode's (T,) rewards: update the statistics with its discounted
        returns, then return ``clip(r / sqrt(var + 1e-8), -10, 10)`` as float32."""
        if not self.enabled or len(rewards) == 0:
            return rewards
        returns = torch.from_numpy(self.discounted_returns(rewards))
        self.mean, self.var, self.count = merge_moments(self.mean, self.var, self.count, returns)
        scaled = np.asarray(rewards, dtype=np.float64) / float(torch.sqrt(self.var + NORM_EPS))
        return np.clip(scaled, -REWARD_CLIP, REWARD_CLIP).astype(np.float32)

    def state_dict(self) -> dict[str, Tensor]:
        """Tensors only (checkpoints load with ``weights_only=True``)."""
        return {"mean": self.mean.clone(), "var": self.var.clone(), "count": self.count.clone()}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        self.mean = state["mean"].to(torch.float64).clone()
        self.var = state["var"].to(torch.float64).clone()
        self.count = state["count"].to(torch.float64).clone()
