"""PPO building blocks: GAE, the configuration, and one update over sequences (paper §V).

- :func:`compute_gae`: generalized advantage estimation on the *unshifted* path (DESIGN.md
  §7): the learner supplies ``values[t] = V(o_t)`` and ``next_values[t] = V(o_{t+1})`` for
  every step itself, rather than TorchRL's value estimators running the (recurrent) critic
  on shifted tensordicts. The recursion is TorchRL's functional
  :func:`torchrl.objectives.value.functional.generalized_advantage_estimate`.
- :class:`PPOConfig`: hyperparameters with documented defaults (the paper gives none).
- :class:`SequenceBatch` and :func:`ppo_update`: the clipped surrogate objective over
  minibatches of whole sequences (columns of a (T, B) batch), so that the LSTM is replayed
  from each sequence's stored initial state.

Why not TorchRL's ``ClipPPOLoss``: it calls the actor and the critic as two separate
TensorDict modules, which for our shared LSTM means two passes through the trunk per
minibatch, and its recurrent path goes through ``LSTMModule``'s recurrent mode and ``is_init``
keys (the ~3 ms/step overhead we avoid in rollouts); the critic warm-up (only the critic
head learns) would need a second loss object. The clipped objective is ~20 lines below.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, fields

import torch
from torch import Tensor, nn
from torchrl.objectives.value.functional import generalized_advantage_estimate

from rfl.errors import ConfigError
from rfl.learn.models import ActorCritic, Obs, State, entropy, log_prob

# ----------------------------------------------------------------------------------------
# GAE
# ----------------------------------------------------------------------------------------


def compute_gae(
    rewards: Tensor,
    values: Tensor,
    next_values: Tensor,
    dones: Tensor,
    truncated: Tensor,
    gamma: float,
    lam: float,
) -> tuple[Tensor, Tensor]:
    """Generalized advantage estimates and value targets (Schulman et al. 2016).

    ``delta_t = r_t + gamma * (1 - terminated_t) * next_values_t - values_t`` and
    ``A_t = delta_t + gamma * lam * (1 - done_t) * A_{t+1}``: a terminated episode (the
    peg inserted, a failure) bootstraps with zero, a truncated one (time limit) with the
    value of its final observation, and no advantage flows across an episode boundary.

    Args:
        rewards: (T, B) rewards of the transitions ``o_t --a_t--> o_{t+1}``.
        values: (T, B) ``V(o_t)``, computed by the learner (e.g. ``evaluate_sequence``).
        next_values: (T, B) ``V(o_{t+1})``, read wherever the step did not terminate; for
            a truncated step ``o_{t+1}`` is that episode's final observation (not the next
            episode's first), its value computed with the recurrent state after step t
            (e.g. one extra ``step`` on the final observation in the rollout). Or a
            bootstrap (B,) ``V(o_T)``, the value of the observation after the last step
            (the final observation if the last step truncated), in which case
            ``next_values[t] = values[t+1]`` and no step before the last may be truncated.
        dones: (T, B) bool, the episode ended at step t (terminated or truncated).
        truncated: (T, B) bool, it ended by the time limit (implies done).
        gamma: discount in (0, 1].
        lam: GAE lambda in [0, 1].

    Returns:
        advantages (T, B), returns (T, B) = advantages + values (the value targets).
    """
    if rewards.ndim != 2:
        raise ValueError(f"rewards must be (T, B), got shape {tuple(rewards.shape)}")
    shape = rewards.shape
    dones = dones.to(torch.bool)
    truncated = truncated.to(torch.bool)
    for name, t in (("values", values), ("dones", dones), ("truncated", truncated)):
        if t.shape != shape:
            raise ValueError(f"{name} must have shape {tuple(shape)}, got {tuple(t.shape)}")
    if next_values.shape == shape[1:]:
        if truncated[:-1].any():
            raise ValueError(
                "a truncated step before the last needs its final observation's value: "
                "pass next_values as (T, B)"
            )
        next_values = torch.cat([values[1:], next_values.unsqueeze(0)], dim=0)
    elif next_values.shape != shape:
        raise ValueError(
            f"next_values must be (T, B) {tuple(shape)} or (B,), got {tuple(next_values.shape)}"
        )
    done = dones | truncated
    terminated = done & ~truncated

    def to_torchrl(x: Tensor) -> Tensor:  # (T, B) -> (B, T, 1), time at dim -2
        return x.transpose(0, 1).unsqueeze(-1)

    # gamma and lambda as 0-d tensors of the values' dtype: TorchRL multiplies them with int
    # masks, which with Python floats would round them to float32 even for float64 values.
    adv, ret = generalized_advantage_estimate(
        torch.as_tensor(gamma, dtype=values.dtype, device=values.device),
        torch.as_tensor(lam, dtype=values.dtype, device=values.device),
        state_value=to_torchrl(values),
        next_state_value=to_torchrl(next_values),
        reward=to_torchrl(rewards),
        done=to_torchrl(done),
        terminated=to_torchrl(terminated),
    )
    return adv.squeeze(-1).transpose(0, 1), ret.squeeze(-1).transpose(0, 1)


# ----------------------------------------------------------------------------------------
# Configuration
# ----------------------------------------------------------------------------------------


ADVANTAGE_EPS = 1e-5
"""Added to the advantages' std before dividing (Kostrikov's PPO)."""

LR_SCHEDULES = ("constant", "linear")
"""The values of ``algo.lr_schedule`` (:meth:`PPOConfig.learning_rate`)."""


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters. The paper gives none but names the implementation it used,
    Kostrikov's pytorch-a2c-ppo-acktr: the defaults are that implementation's MuJoCo command
    (``--lr 3e-4 --entropy-coef 0 --value-loss-coef 0.5 --ppo-epoch 10 --num-mini-batch 32
    --gamma 0.99 --gae-lambda 0.95 --use-linear-lr-decay``) and its defaults (clip 0.2, Adam
    eps 1e-5, max grad norm 0.5, clipped value loss). ``conf/algo/ppo.yaml`` gives each
    value's source; ``docs/deviations.md`` where rfl differs.

    Attributes:
        gamma: discount, 0.99.
        gae_lambda: GAE lambda, 0.95.
        clip_epsilon: surrogate (and value) clip range, 0.2.
        entropy_coef: entropy bonus, 0.0.
        value_coef: weight of the value loss in the shared-trunk loss, 0.5.
        lr: Adam learning rate, 3e-4 (at the start of training).
        lr_schedule: ``linear`` (the default, ``--use-linear-lr-decay``): the learning rate
            falls linearly from ``lr`` at the first training episode to 0 at the last (by the
            training episodes before each update, so a resumed run follows the same
            schedule); or ``constant``.
        adam_eps: Adam epsilon, 1e-5.
        max_grad_norm: global gradient-norm clip, 0.5.
        epochs: passes over the batch per update, 10.
        num_minibatches: minibatches per epoch, 32, each a set of whole sequences (columns of
            the (T, B) batch) so that the LSTM replays them from their stored initial
            states; with fewer sequences than this (16 episodes per update), one sequence
            per minibatch, as Kostrikov's recurrent generator, which never splits a sequence.
        normalize_advantages: standardise advantages over the batch's valid steps (once per
            update, over the whole batch: per-minibatch statistics over a few sequences of
            sparse rewards would be noisy).
        target_kl: stop the update after an epoch whose mean approximate KL exceeds this;
            None: never (the clip alone bounds the step).
        normalize_observations, normalize_returns: Kostrikov's ``VecNormalize``
            (:mod:`rfl.learn.normalization`), applied by the model and the trainer.
        clip_value_loss: the value loss is ``max((V - R)^2, (V_clip - R)^2)`` with ``V_clip``
            the rollout's value moved by at most ``clip_epsilon`` towards ``V`` (Kostrikov's
            ``use_clipped_value_loss``, on by default there); False: ``(V - R)^2``.
        critic_warmup_episodes: the first 50 finished episodes only the critic learns
            (paper §V): see :meth:`actor_frozen`.
    """

    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_epsilon: float = 0.2
    entropy_coef: float = 0.0
    value_coef: float = 0.5
    lr: float = 3e-4
    lr_schedule: str = "linear"
    adam_eps: float = 1e-5
    max_grad_norm: float = 0.5
    epochs: int = 10
    num_minibatches: int = 32
    normalize_advantages: bool = True
    target_kl: float | None = None
    normalize_observations: bool = True
    normalize_returns: bool = True
    clip_value_loss: bool = True
    critic_warmup_episodes: int = 50

    def __post_init__(self) -> None:
        def bad(name: str, why: str) -> ConfigError:
            return ConfigError(f"algo.{name}", f"{why}, got {getattr(self, name)!r}")

        if not 0.0 < self.gamma <= 1.0:
            raise bad("gamma", "must be in (0, 1]")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise bad("gae_lambda", "must be in [0, 1]")
        if not 0.0 < self.clip_epsilon < 1.0:
            raise bad("clip_epsilon", "must be in (0, 1)")
        for name in ("entropy_coef", "value_coef"):
            if not getattr(self, name) >= 0.0:
                raise bad(name, "must be >= 0")
        for name in ("lr", "adam_eps", "max_grad_norm"):
            if not getattr(self, name) > 0.0:
                raise bad(name, "must be > 0")
        for name in ("epochs", "num_minibatches"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise bad(name, "must be an integer >= 1")
        if self.lr_schedule not in LR_SCHEDULES:
            raise bad("lr_schedule", f"must be one of {', '.join(LR_SCHEDULES)}")
        if self.target_kl is not None and not self.target_kl > 0.0:
            raise bad("target_kl", "must be > 0 or None")
        if not isinstance(self.critic_warmup_episodes, int) or self.critic_warmup_episodes < 0:
            raise bad("critic_warmup_episodes", "must be an integer >= 0")

    def learning_rate(self, progress: float) -> float:
        """The learning rate of an update made at ``progress`` in [0, 1] (the fraction of
        the run's training episodes finished before it)."""
        if self.lr_schedule == "linear":
            return self.lr * (1.0 - min(max(progress, 0.0), 1.0))
        return self.lr

    def actor_frozen(self, episodes_finished: int) -> bool:
        """Whether an update after ``episodes_finished`` training episodes leaves the actor
        unchanged (critic warm-up)."""
        return episodes_finished < self.critic_warmup_episodes


def set_learning_rate(optimizer: torch.optim.Optimizer, lr: float) -> None:
    """Set every parameter group's learning rate (before an update)."""
    for group in optimizer.param_groups:
        group["lr"] = lr


def make_optimizer(model: nn.Module, cfg: PPOConfig) -> torch.optim.Adam:
    """Adam over all the model's parameters with ``cfg.lr`` and ``cfg.adam_eps``."""
    return torch.optim.Adam(model.parameters(), lr=cfg.lr, eps=cfg.adam_eps)


# ----------------------------------------------------------------------------------------
# Batch
# ----------------------------------------------------------------------------------------


def _select_obs(obs: Obs, idx: Tensor) -> Obs:
    if isinstance(obs, Tensor):
        return obs[:, idx]
    if isinstance(obs, Mapping):
        return {k: v[:, idx] for k, v in obs.items()}
    return obs[:, idx]  # a TensorDict


@dataclass
class SequenceBatch:
    """B sequences of T policy steps, the learner's input (time first).

    A column is one environment's stream (episodes back to back, reset where
    ``episode_starts``) or one episode padded to T (padding marked false in ``mask``).

    Attributes:
        obs: (T, B, obs_dim), or a mapping / TensorDict of (T, B, ...) tensors.
        actions: (T, B, A) raw (unclipped) samples, as fed to :func:`log_prob`.
        log_probs: (T, B) log-probabilities of ``actions`` under the rollout policy.
        advantages: (T, B) from :func:`compute_gae` (not normalised).
        returns: (T, B) value targets (advantages + the values they were computed from).
        episode_starts: (T, B) bool, true where ``obs[t]`` is an episode's first.
        initial_state: the model's recurrent state before ``obs[0]``, each (B, ...); ``()``
            for a feed-forward model.
        mask: (T, B) bool, the valid (not padding) steps; None: all valid.
    """

    obs: Obs
    actions: Tensor
    log_probs: Tensor
    advantages: Tensor
    returns: Tensor
    episode_starts: Tensor
    initial_state: State = ()
    mask: Tensor | None = None

    def __post_init__(self) -> None:
        shape = self.log_probs.shape
        if len(shape) != 2:
            raise ValueError(f"log_probs must be (T, B), got {tuple(shape)}")
        if self.actions.shape[:2] != shape or self.actions.ndim != 3:
            raise ValueError(f"actions must be (T, B, A) with (T, B) = {tuple(shape)}")
        for f in fields(self):
            if f.name in ("advantages", "returns", "episode_starts", "mask"):
                t = getattr(self, f.name)
                if t is not None and t.shape != shape:
                    raise ValueError(f"{f.name} must be {tuple(shape)}, got {tuple(t.shape)}")
        for s in self.initial_state:
            if s.shape[0] != shape[1]:
                raise ValueError(f"initial_state tensors must have B = {shape[1]} rows first")

    @property
    def num_sequences(self) -> int:
        """B."""
        return int(self.log_probs.shape[1])

    def valid(self) -> Tensor:
        """(T, B) float mask of valid steps."""
        if self.mask is None:
            return torch.ones_like(self.log_probs)
        return self.mask.to(self.log_probs.dtype)

    def select(self, idx: Tensor) -> SequenceBatch:
        """The sequences (columns) ``idx`` (1-D long tensor)."""
        return SequenceBatch(
            obs=_select_obs(self.obs, idx),
            actions=self.actions[:, idx],
            log_probs=self.log_probs[:, idx],
            advantages=self.advantages[:, idx],
            returns=self.returns[:, idx],
            episode_starts=self.episode_starts[:, idx],
            initial_state=tuple(s[idx] for s in self.initial_state),
            mask=None if self.mask is None else self.mask[:, idx],
        )


# ----------------------------------------------------------------------------------------
# Update
# ----------------------------------------------------------------------------------------


def _masked_mean(x: Tensor, w: Tensor) -> Tensor:
    return (x * w).sum() / w.sum().clamp_min(1.0)


@contextmanager
def _train_only(model: nn.Module, trainable: list[nn.Parameter]) -> Iterator[None]:
    """Turn off ``requires_grad`` of every parameter not in ``trainable`` (then restore)."""
    keep = {id(p) for p in trainable}
    saved = [(p, p.requires_grad) for p in model.parameters()]
    try:
        for p, _ in saved:
            if id(p) not in keep:
                p.requires_grad_(False)
        yield
    finally:
        for p, flag in saved:
            p.requires_grad_(flag)


def ppo_update(
    model: ActorCritic,
    optimizer: torch.optim.Optimizer,
    batch: SequenceBatch,
    cfg: PPOConfig,
    actor_frozen: bool,
    *,
    generator: torch.Generator,
) -> dict[str, float]:
    """One PPO update: ``cfg.epochs`` passes over minibatches of whole sequences.

    Loss (means over valid steps), as Kostrikov's ``PPO.update``:
    ``-min(r A, clip(r, 1 - eps, 1 + eps) A) + value_coef * L_V - entropy_coef H`` with
    ``r = exp(log_prob_new - log_prob_old)`` and ``L_V = max((V - R)^2, (V_clip - R)^2)``
    (``clip_value_loss``; else ``(V - R)^2``), ``V_clip = V_old + clip(V - V_old, -eps, eps)``.

    Critic warm-up (``actor_frozen``, paper §V: "the first 50 episodes only learn the
    critic"): only the critic head (``model.critic_head``) is trained, on the value loss
    alone; the shared trunk (encoder + LSTM, or CNN + state latent), the actor head and
    ``log_std`` get no gradient (``requires_grad`` off, gradients None so Adam skips them).
    Training the trunk by the value loss would change the actor's features, hence its
    actions, so the warm-up keeps the policy exactly the plain controller (tested).

    Args:
        model: the actor-critic.
        optimizer: over ``model.parameters()`` (see :func:`make_optimizer`).
        batch: the sequences (from the rollout policy, whose log-probs it stores).
        cfg: hyperparameters.
        actor_frozen: critic warm-up (see above; :meth:`PPOConfig.actor_frozen`).
        generator: RNG of the minibatch shuffle.

    Returns:
        Metrics averaged over the minibatch steps, named ``train/...``.
    """
    valid = batch.valid()
    adv_all = batch.advantages
    if cfg.normalize_advantages:  # as Kostrikov's: (A - mean) / (std + 1e-5), unbiased std
        mu = _masked_mean(adv_all, valid)
        n = valid.sum()
        var = ((adv_all - mu).pow(2) * valid).sum() / (n - 1.0).clamp_min(1.0)
        adv_all = (adv_all - mu) / (var.sqrt() + ADVANTAGE_EPS)
    old_values = batch.returns - batch.advantages

    params = list(model.parameters())
    trainable = list(model.critic_head_parameters()) if actor_frozen else params
    n_mb = min(cfg.num_minibatches, batch.num_sequences)
    sums: dict[str, float] = {}
    n_steps = 0
    epochs_run = 0

    def add(name: str, value: Tensor | float) -> None:
        sums[name] = sums.get(name, 0.0) + float(value)

    model.train()
    with _train_only(model, trainable):
        for _ in range(cfg.epochs):
            epochs_run += 1
            epoch_kl = 0.0
            perm = torch.randperm(batch.num_sequences, generator=generator)
            chunks = perm.tensor_split(n_mb)
            for idx in chunks:
                mb = batch.select(idx)
                w = valid[:, idx]
                adv = adv_all[:, idx]
                mean, log_std, values = model.evaluate_sequence(
                    mb.obs, mb.initial_state, mb.episode_starts
                )
                value_error = (values - mb.returns).pow(2)
                if cfg.clip_value_loss:
                    old = old_values[:, idx]
                    clipped = old + (values - old).clamp(-cfg.clip_epsilon, cfg.clip_epsilon)
                    value_error = torch.max(value_error, (clipped - mb.returns).pow(2))
                value_loss = _masked_mean(value_error, w)
                log_ratio = log_prob(mean, log_std, mb.actions) - mb.log_probs
                ratio = log_ratio.exp()
                surrogate = torch.min(
                    ratio * adv,
                    ratio.clamp(1.0 - cfg.clip_epsilon, 1.0 + cfg.clip_epsilon) * adv,
                )
                policy_loss = -_masked_mean(surrogate, w)
                ent = _masked_mean(entropy(log_std), w)
                if actor_frozen:
                    loss = cfg.value_coef * value_loss
                else:
                    loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * ent

                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = nn.utils.clip_grad_norm_(trainable, cfg.max_grad_norm)
                optimizer.step()

                with torch.no_grad():
                    kl = _masked_mean((ratio - 1.0) - log_ratio, w)
                    clipped = (ratio - 1.0).abs() > cfg.clip_epsilon
                    add("train/loss", loss)
                    add("train/policy_loss", policy_loss)
                    add("train/value_loss", value_loss)
                    add("train/entropy", ent)
                    add("train/approx_kl", kl)
                    add("train/clip_fraction", _masked_mean(clipped.to(w.dtype), w))
                    add("train/grad_norm", grad_norm)
                epoch_kl += float(kl) / len(chunks)
                n_steps += 1
            if cfg.target_kl is not None and epoch_kl > cfg.target_kl:
                break

    metrics = {k: v / max(n_steps, 1) for k, v in sums.items()}
    with torch.no_grad():
        ret_var = _masked_mean((batch.returns - _masked_mean(batch.returns, valid)).pow(2), valid)
        res = batch.returns - old_values  # the (unnormalised) advantages
        res_var = _masked_mean((res - _masked_mean(res, valid)).pow(2), valid)
        explained = 1.0 - float(res_var) / float(ret_var) if float(ret_var) > 0 else math.nan
        metrics["train/explained_variance"] = explained
        metrics["train/std"] = float(model.actor_log_std.exp().mean())
    metrics["train/actor_frozen"] = float(actor_frozen)
    metrics["train/epochs"] = float(epochs_run)
    metrics["train/minibatch_steps"] = float(n_steps)
    return metrics
