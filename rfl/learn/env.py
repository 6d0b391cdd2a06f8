"""TorchRL adapter: the controlled insertion as an :class:`~torchrl.envs.EnvBase`.

TorchRL's ``DMControlWrapper`` accepts only ``dm_control.rl.control.Environment`` and refuses
a ``composer.Environment`` (DESIGN.md §7), so :class:`InsertionEnv` wraps
:func:`rfl.sim.build_env` itself. Every ``step`` is one *policy step*
(:meth:`~rfl.sim.insertion.InsertionEnvironment.step_to_policy`): the action is applied for
one 25 ms control step, then the controller runs alone through the states where the policy
does not act, until the policy's next state or the end of the episode.

Output keys (batch size ``()``, all on ``device``):

- ``observation`` (12,) float32 and, for ``observation="vision"``, ``pixels`` (84, 84, 3)
  uint8: see :mod:`rfl.learn.observations`.
- ``reward`` (1,) float32: the sparse reward (1 when the tcp is within 5 mm of the goal,
  paper §V-A) summed over the control steps of the policy step; the episode ends at the
  first success, so an episode's return is 0 or 1. 0 on a fault.
- ``terminated`` (1,) bool: the task succeeded, the state machine finished (its own success
  or recovery after an error) or a physics fault happened. ``truncated`` (1,) bool: the time
  limit ended the episode (composer's last step with none of those). ``done`` = either.
- Metrics, also in the observation spec: ``success`` (1,) bool (the reward was earned),
  ``fault`` (1,) bool (a physics fault or a non-finite action ended the episode: a NaN or
  inf action is refused before it reaches the simulator, 0 control steps, and the episode
  ends as a failure),
  ``fsm_state`` (1,) int64 (:class:`rfl.control.fsm.State`, after the step) and
  ``control_steps`` (1,) int64 (25 ms control steps this call ran: the reset's count is
  the steps before the policy's first action; summed over an episode, its length).

An episode that ends before the policy ever acts (always with ``residual=none``, whose
action is empty: the state machine alone; rarely otherwise, e.g. a state-machine error before
the policy's states) is reported as a one-step episode: ``reset`` returns the last
observation with ``done`` False (TorchRL forbids a done reset), and the next ``step`` ignores
its action and returns the stored outcome.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from omegaconf import DictConfig
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from rfl.control.fsm import State
from rfl.learn.observations import ObservationBuilder
from rfl.sim import build_env

_SEED_MODULUS = 2**32
"""``np.random.RandomState.seed`` takes seeds in [0, 2**32)."""


class _Outcome(NamedTuple):
    """What one call of the composer environment produced (numbers for the tensordict)."""

    reward: float
    terminated: bool
    truncated: bool
    success: bool
    fault: bool
    control_steps: int


class InsertionEnv(EnvBase):
    """The peg-in-hole insertion under the controller, one policy step per ``step``.

    Args:
        cfg: the root config (:func:`rfl.config.compose_config`); ``cfg.seed`` seeds the
            episode sequence until :meth:`set_seed` is called.
        observation: ``"proprio"`` (paper §V-C) or ``"vision"`` (§V-B).
        device: where the tensordicts live.
        pos_std_m, ori_std_rad: hole-pose stds (m, rad) from the first reset on; default:
            the uncertainty group's ``eval`` level.

    The action is the residual policy's, ``[-1, 1]^d`` float32 with ``d`` the residual
    mode's size (0 for ``residual=none``: a zero-size action, and every episode is one step).
    """

    def __init__(
        self,
        cfg: DictConfig,
        observation: str = "proprio",
        device: torch.device | str = "cpu",
        pos_std_m: float | None = None,
        ori_std_rad: float | None = None,
    ) -> None:
        super().__init__(device=device, batch_size=torch.Size([]))
        self.cfg = cfg
        self.observation_kind = observation
        self.builder = ObservationBuilder(cfg, observation)
        self._composer = build_env(cfg, pos_std_m=pos_std_m, ori_std_rad=ori_std_rad)
        self._action_dim = int(self._composer.action_spec().shape[0])
        self._pending: _Outcome | None = None
        self._needs_reset = True
        self._make_specs()

    # ---- specs --------------------------------------------------------------------------

    def _make_specs(self) -> None:
        dev = self.device
        obs = {}
        for key, spec in self.builder.specs.items():
            dtype = getattr(torch, spec.dtype.name)
            if spec.low is None:
                obs[key] = Unbounded(shape=spec.shape, dtype=dtype, device=dev)
            else:
                obs[key] = Bounded(spec.low, spec.high, shape=spec.shape, dtype=dtype, device=dev)
        obs["success"] = Categorical(2, shape=(1,), dtype=torch.bool, device=dev)
        obs["fault"] = Categorical(2, shape=(1,), dtype=torch.bool, device=dev)
        obs["fsm_state"] = Categorical(len(State), shape=(1,), dtype=torch.int64, device=dev)
        obs["control_steps"] = Unbounded(shape=(1,), dtype=torch.int64, device=dev)
        self.observation_spec = Composite(obs, shape=(), device=dev)
        self.action_spec = Bounded(
            -1.0, 1.0, shape=(self._action_dim,), dtype=torch.float32, device=dev
        )
        self.reward_spec = Unbounded(shape=(1,), dtype=torch.float32, device=dev)
        self.done_spec = Composite(
            done=Categorical(2, shape=(1,), dtype=torch.bool, device=dev),
            terminated=Categorical(2, shape=(1,), dtype=torch.bool, device=dev),
            truncated=Categorical(2, shape=(1,), dtype=torch.bool, device=dev),
            shape=(),
            device=dev,
        )

    # ---- the wrapped environment --------------------------------------------------------

    @property
    def composer_env(self):
        """The wrapped :class:`~rfl.sim.insertion.InsertionEnvironment`."""
        return self._composer

    @property
    def task(self):
        """The :class:`~rfl.sim.insertion.InsertionTask`."""
        return self._composer.task

    @property
    def uncertainty(self) -> tuple[float, float]:
        """(pos_std in m, ori_std in rad) used at the next reset."""
        return self._composer.task.uncertainty

    def set_uncertainty(self, pos_std_m: float, ori_std_rad: float) -> None:
        """Hole-pose stds (m, rad) from the next reset on (the curriculum, between episodes)."""
        self._composer.task.set_uncertainty(pos_std_m, ori_std_rad)

    # ---- EnvBase ------------------------------------------------------------------------

    def _set_seed(self, seed: int | None) -> None:
        """Reseed the episode sequence: the same seed gives the same episodes from the next
        reset on (hole poses; the simulation itself is deterministic). ``None``: unchanged."""
        if seed is not None:
            self._composer.random_state.seed(int(seed) % _SEED_MODULUS)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        timestep, steps = self._composer.reset_to_policy()
        self.builder.reset(self._composer)
        self._pending = self._outcome(timestep, steps=0) if timestep.last() else None
        self._needs_reset = False
        return self._output(_Outcome(0.0, False, False, False, False, steps), reward=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self._needs_reset:
            raise RuntimeError("InsertionEnv.step after the episode ended: call reset() first")
        if self._pending is not None:
            # The episode ended before the policy acted; its action has no effect.
            outcome, self._pending = self._pending, None
        else:
            action = tensordict.get("action").detach().to("cpu", torch.float64).numpy()
            if not np.isfinite(action).all():
                # A broken policy: end the episode as a fault before the action reaches the
                # simulator (the task would see it only if the state machine's tick kept it
                # in a policy state; otherwise the action would be dropped silently).
                outcome = _Outcome(0.0, True, False, False, True, 0)
            else:
                timestep, steps = self._composer.step_to_policy(action)
                outcome = self._outcome(timestep, steps)
        self._needs_reset = outcome.terminated or outcome.truncated
        return self._output(outcome, reward=True)

    def _outcome(self, timestep, steps: int) -> _Outcome:
        task = self._composer.task
        fault = task.fault is not None
        success = bool(task.success) and not fault
        last = timestep.last()
        terminated = last and (success or fault or task.fsm.finished)
        reward = 0.0 if fault else float(timestep.reward or 0.0)
        return _Outcome(reward, terminated, last and not terminated, success, fault, steps)

    def _output(self, outcome: _Outcome, reward: bool) -> TensorDictBase:
        from_numpy = torch.from_numpy  # ~1 us a call; torch.tensor and slicing cost more
        source = {key: from_numpy(value) for key, value in self.builder(self._composer).items()}
        flags = np.array(
            [
                outcome.success,
                outcome.fault,
                outcome.terminated or outcome.truncated,
                outcome.terminated,
                outcome.truncated,
            ]
        )
        counts = np.array([int(self._composer.task.fsm.state), outcome.control_steps], np.int64)
        source.update(
            success=from_numpy(flags[0:1]),
            fault=from_numpy(flags[1:2]),
            done=from_numpy(flags[2:3]),
            terminated=from_numpy(flags[3:4]),
            truncated=from_numpy(flags[4:5]),
            fsm_state=from_numpy(counts[0:1]),
            control_steps=from_numpy(counts[1:2]),
        )
        if reward:
            source["reward"] = from_numpy(np.array([outcome.reward], np.float32))
        return TensorDict(source, batch_size=torch.Size([]), device=self.device)

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Release the renderer and the composer environment."""
        if not self.is_closed:
            self.builder.close()
            self._composer.close()
        super().close(raise_if_closed=raise_if_closed)


__all__ = ["InsertionEnv"]
