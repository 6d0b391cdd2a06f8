"""Fixed policies for evaluating and tracing a residual mode without training.

``policy=zero`` (always 0: the plain controller), ``policy=random`` (uniform in [-1, 1]^d,
seeded from the run's seed) and ``policy=constant`` (``policy.value``: a scalar for every
dimension or a list of d values). Each is a callable ``timestep -> action (d,)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from omegaconf import DictConfig, ListConfig

from rfl.errors import ConfigError

Policy = Callable[[object], np.ndarray]


def make_fixed_policy(policy_cfg: DictConfig, action_dim: int, seed: int) -> Policy:
    """The policy of ``policy_cfg`` for actions of size ``action_dim``.

    Raises:
        ConfigError: an unknown policy, or a ``policy.value`` of the wrong size or range.
    """
    name = policy_cfg.name
    if name == "zero":
        zero = np.zeros(action_dim)
        return lambda timestep: zero
    if name == "random":
        rng = np.random.default_rng(seed)
        return lambda timestep: rng.uniform(-1.0, 1.0, size=action_dim)
    if name == "constant":
        raw = policy_cfg.value
        values = list(raw) if isinstance(raw, ListConfig | list | tuple) else [raw]
        try:
            value = np.asarray(values, float)
        except (TypeError, ValueError):
            raise ConfigError("policy.value", f"must be numbers, got {raw!r}") from None
        if value.size == 1:
            value = np.full(action_dim, float(value[0]))
        if value.shape != (action_dim,):
            raise ConfigError(
                "policy.value",
                f"needs 1 or {action_dim} values for this residual, got {value.size}",
            )
        if not np.all(np.isfinite(value)) or np.any(np.abs(value) > 1.0):
            raise ConfigError("policy.value", f"actions are in [-1, 1], got {value.tolist()}")
        return lambda timestep: value
    if name == "checkpoint":
        raise ConfigError("policy.name", "policy=checkpoint needs a trained policy (rfl.run)")
    raise ConfigError("policy.name", f"unknown policy '{name}'; use zero, random or constant")
