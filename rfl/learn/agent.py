"""The actor-critic as the episode loop's policy: observation -> ``model.step`` -> action.

:class:`ModelPolicy` is the one place where an observation from the environment becomes the
model's input and the model's output becomes an action; :func:`rfl.sim.episode.run_episode`
asks it once per policy step. Training subclasses it to explore and record
(:class:`rfl.learn.rollout.RolloutPolicy`); ``policy=checkpoint`` is it with the mean action
(:class:`rfl.policies.CheckpointPolicy`).

Rollouts call the plain module's lean ``step`` (one forward, no TensorDict): the learner's
TorchRL modules on the same weights cost about twice as much per step (``python -m rfl.bench
--only policy_step``, :mod:`rfl.benchmarks.policy_step`).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from rfl.learn.actor_critic import PIXELS_KEY, STATE_KEY, ActorCritic, Obs, State
from rfl.learn.observations import ObservationBuilder


def model_input(obs: dict[str, np.ndarray]) -> Obs:
    """An observation of :class:`~rfl.learn.observations.ObservationBuilder` as a batch of
    one for the model: the state (1, D) tensor, or pixels (1, H, W, 3) and state (1, D)."""
    state = torch.from_numpy(obs["observation"])[None]
    if "pixels" in obs:
        return {PIXELS_KEY: torch.from_numpy(obs["pixels"])[None], STATE_KEY: state}
    return state


class ModelPolicy:
    """The model's mean action, one policy step at a time (the episode loop's policy).

    Args:
        model: the actor-critic (in eval mode for rollouts).
        builder: the observation builder of the run the model was trained in.
        env: the environment it acts in (also bound again by every :meth:`reset`).
    """

    def __init__(self, model: ActorCritic, builder: ObservationBuilder, env=None) -> None:
        self.model, self.builder, self.env = model, builder, env
        self.state: State = model.initial_state(1)

    def reset(self, env) -> None:
        """Start of an episode: bind the observations to ``env``, clear the recurrent state."""
        self.env = env
        self.builder.reset(env)
        self.state = self.model.initial_state(1)

    def __call__(self, timestep) -> np.ndarray:
        """The action (d,) float64 for the current state of ``env``."""
        obs = self.builder(self.env)
        with torch.inference_mode():  # ~20 % cheaper per op than no_grad at batch one
            mean, log_std, value, self.state = self.model.step(model_input(obs), self.state)
            raw = self.raw_action(mean, log_std)
            self.record(obs, raw, mean, log_std, value)
        return raw[0].numpy().astype(np.float64)

    def raw_action(self, mean: Tensor, log_std: Tensor) -> Tensor:
        """The (1, A) action before the env's clip: here the mean."""
        return mean

    def record(
        self, obs: dict[str, np.ndarray], raw: Tensor, mean: Tensor, log_std: Tensor, value: Tensor
    ) -> None:
        """Called at every policy step with its observation and the model's outputs."""

    def value(self) -> float:
        """The critic's value of the current observation after the steps so far (the
        bootstrap of an episode that the time limit truncated)."""
        obs = self.builder(self.env)
        _, _, value, _ = self.model.step(model_input(obs), self.state)
        return float(value[0])
