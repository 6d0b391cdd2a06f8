"""The policy's action distribution: an unbounded diagonal Gaussian with a learnt log std.

``N(mean, exp(log_std)^2)`` with a state-independent, learnable ``log_std``. The environment
clips the action to [-1, 1] before scaling it (:meth:`rfl.residual.base.ResidualMode.scaled`).
The buffer stores the raw (unclipped) sample and PPO's ratio uses :func:`log_prob` of that raw
sample: the clip is a fixed, deterministic map applied by the env after sampling, so the
policy-gradient estimate over the raw sample is unbiased, and the ratio new/old compares the
same quantity on both sides. (A tanh squash would need a Jacobian correction and push
probability mass to the saturated ends; the zero mean start and ``log_std = -1.6`` (std 0.2,
:data:`DEFAULT_INIT_LOG_STD`) keep almost all samples inside [-1, 1] anyway.)

- :func:`log_prob`, :func:`entropy`: the densities, summed over the action dims;
- :class:`DiagonalGaussian`: the same as a ``torch.distributions.Distribution``, the
  distribution class of the TorchRL actor (:mod:`rfl.learn.modules`), whose ``log_prob`` and
  ``entropy`` are these functions (so TorchRL's loss and the rollout compute the same bits);
- :func:`sample_action`, :class:`HeldNoise`: exploration with an explicit generator.
"""

from __future__ import annotations

import math
from typing import ClassVar

import torch
from torch import Tensor
from torch.distributions import Distribution, constraints

from rfl.errors import ConfigError

DEFAULT_INIT_LOG_STD = -1.6
"""Initial log std of every action dim: std e^-1.6 = 0.2 of the [-1, 1] action range
(``model.init_log_std``)."""

_LOG_2PI = math.log(2.0 * math.pi)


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


def standard_noise(like: Tensor, generator: torch.Generator) -> Tensor:
    """``N(0, 1)`` draws of ``like``'s shape, dtype and device from ``generator``."""
    return torch.randn(like.shape, generator=generator, dtype=like.dtype, device=like.device)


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
        return mean + log_std.exp() * self.draw(mean)

    def draw(self, like: Tensor) -> Tensor:
        """This step's standard-normal draw, of ``like``'s shape and dtype: a fresh one every
        ``hold_steps`` calls, else the one before."""
        if self._noise is None or self._steps % self.hold_steps == 0:
            self._noise = standard_noise(like, self.generator)
        self._steps += 1
        return self._noise


class DiagonalGaussian(Distribution):
    """``N(loc, exp(log_std)^2)`` over the last dim, parametrised by the log std itself.

    TorchRL's ``ProbabilisticTensorDictModule`` builds it from the ``loc`` and ``log_std``
    entries; ``torch.distributions.Normal`` would take ``scale = exp(log_std)`` and take its
    log again, which rounds differently from :func:`log_prob` (the rollout's).

    Args:
        loc: (..., A) means.
        log_std: (..., A) log standard deviations.
    """

    arg_constraints: ClassVar[dict] = {"loc": constraints.real, "log_std": constraints.real}
    support = constraints.real_vector
    has_rsample = True

    def __init__(self, loc: Tensor, log_std: Tensor, validate_args: bool | None = None) -> None:
        self.loc, self.log_std = torch.broadcast_tensors(loc, log_std)
        super().__init__(
            self.loc.shape[:-1], self.loc.shape[-1:], validate_args=validate_args or False
        )

    @property
    def mean(self) -> Tensor:
        return self.loc

    @property
    def mode(self) -> Tensor:
        return self.loc

    @property
    def deterministic_sample(self) -> Tensor:
        """The mean: the evaluation action (TorchRL's ``ExplorationType.DETERMINISTIC``)."""
        return self.loc

    @property
    def stddev(self) -> Tensor:
        return self.log_std.exp()

    def rsample(self, sample_shape: torch.Size | tuple = ()) -> Tensor:
        """``loc + exp(log_std) * eps`` with ``eps`` from torch's global RNG."""
        shape = self._extended_shape(torch.Size(sample_shape))
        eps = torch.randn(shape, dtype=self.loc.dtype, device=self.loc.device)
        return self.loc + self.log_std.exp() * eps

    def sample(self, sample_shape: torch.Size | tuple = ()) -> Tensor:
        with torch.no_grad():
            return self.rsample(sample_shape)

    def log_prob(self, value: Tensor) -> Tensor:
        """:func:`log_prob`: (..., A) -> (...,)."""
        return log_prob(self.loc, self.log_std, value)

    def entropy(self) -> Tensor:
        """:func:`entropy`: (...,)."""
        return entropy(self.log_std)
