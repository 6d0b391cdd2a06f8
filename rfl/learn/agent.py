"""The actor-critic as the episode loop's policy: observation -> ``model.step`` -> action.

:class:`ModelPolicy` is the one place where an observation from the environment becomes the
model's input and the model's output becomes an action; :func:`rfl.sim.episode.run_episode`
asks it once per policy step. Training subclasses it to explore and record
(:class:`rfl.learn.rollout.RolloutPolicy`); ``policy=checkpoint`` is it with the mean action
(:class:`rfl.policies.CheckpointPolicy`).

Rollouts step the recurrent model through one numba kernel (:mod:`rfl.learn.policy_kernel`),
other models through their plain ``step`` (one forward, no TensorDict): the learner's TorchRL
modules on the same weights cost about twice as much per step (``python -m rfl.bench --only
policy_step``, :mod:`rfl.benchmarks.policy_step`).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from rfl.learn.actor_critic import PIXELS_KEY, STATE_KEY, ActorCritic, Obs
from rfl.learn.gaussian import log_prob
from rfl.learn.observations import ObservationBuilder
from rfl.learn.policy_kernel import MODE_MEAN, MODE_SAMPLE, MODE_ZERO, PolicyKernel


def model_input(obs: dict[str, np.ndarray]) -> Obs:
    """An observation of :class:`~rfl.learn.observations.ObservationBuilder` as a batch of
    one for the model: the state (1, D) tensor, or pixels (1, H, W, 3) and state (1, D)."""
    state = torch.from_numpy(obs["observation"])[None]
    if "pixels" in obs:
        return {PIXELS_KEY: torch.from_numpy(obs["pixels"])[None], STATE_KEY: state}
    return state


class ModelPolicy:
    """The model's mean action, one policy step at a time (the episode loop's policy).

    The recurrent model steps through its numba kernel where that covers it
    (:class:`~rfl.learn.policy_kernel.PolicyKernel`, weights exported at every
    :meth:`reset`), any other model through its torch ``step``.

    Args:
        model: the actor-critic (in eval mode for rollouts).
        builder: the observation builder of the run the model was trained in.
        env: the environment it acts in (also bound again by every :meth:`reset`).
    """

    def __init__(self, model: ActorCritic, builder: ObservationBuilder, env=None) -> None:
        self.model, self.builder, self.env = model, builder, env
        self.kernel = PolicyKernel.for_model(model)
        self.action_dim = int(model.action_dim)
        self._like = torch.zeros(1, self.action_dim)  # shape and dtype of a noise draw
        self._no_noise = np.zeros(self.action_dim, np.float32)
        self.state = self._initial_state()

    def _initial_state(self):
        if self.kernel is not None:
            return self.kernel.initial_state()
        return self.model.initial_state(1)

    def reset(self, env) -> None:
        """Start of an episode: bind the observations to ``env``, take the model's current
        weights, clear the recurrent state."""
        self.env = env
        self.builder.reset(env)
        if self.kernel is not None:
            self.kernel.refresh()
        self.state = self._initial_state()

    def __call__(self, timestep) -> np.ndarray:
        """The action (d,) float64 for the current state of ``env``."""
        obs = self.builder(self.env)
        raw, log_p, value = self.act(obs)
        self.record(obs, raw, log_p, value)
        return raw.astype(np.float64)

    def act(self, obs: dict[str, np.ndarray]) -> tuple[np.ndarray, float, float]:
        """One step of the model on ``obs``: (raw action (A,) float32, its log-probability
        (nats), the critic's value); the recurrent state advances."""
        mode = self.action_mode()
        if self.kernel is not None:
            noise = self.draw_noise()[0].numpy() if mode == MODE_SAMPLE else self._no_noise
            raw = np.empty(self.action_dim, np.float32)
            log_p, value = self.kernel.step(obs["observation"], self.state, noise, mode, raw)
            return raw, log_p, value
        with torch.inference_mode():  # ~20 % cheaper per op than no_grad at batch one
            mean, log_std, value_t, self.state = self.model.step(model_input(obs), self.state)
            if mode == MODE_ZERO:
                raw_t = torch.zeros_like(mean)
            elif mode == MODE_SAMPLE:
                raw_t = mean + log_std.exp() * self.draw_noise()
            else:
                raw_t = mean
            log_p = float(log_prob(mean, log_std, raw_t)[0])
            return raw_t[0].numpy(), log_p, float(value_t[0])

    def action_mode(self) -> int:
        """Which action this step takes (:mod:`rfl.learn.policy_kernel`'s ``MODE_*``): here
        the mean."""
        return MODE_MEAN

    def draw_noise(self) -> Tensor:
        """The (1, A) standard-normal draw of a sampled action (``MODE_SAMPLE`` only)."""
        raise NotImplementedError(f"{type(self).__name__} takes no sampled actions")

    def record(
        self, obs: dict[str, np.ndarray], raw: np.ndarray, log_p: float, value: float
    ) -> None:
        """Called at every policy step with its observation and :meth:`act`'s outputs."""

    def value(self) -> float:
        """The critic's value of the current observation after the steps so far (the
        bootstrap of an episode that the time limit truncated)."""
        obs = self.builder(self.env)
        if self.kernel is not None:
            state = tuple(s.copy() for s in self.state)  # the state does not advance
            raw = np.empty(self.action_dim, np.float32)
            _, value = self.kernel.step(obs["observation"], state, self._no_noise, MODE_MEAN, raw)
            return value
        _, _, value_t, _ = self.model.step(model_input(obs), self.state)
        return float(value_t[0])
