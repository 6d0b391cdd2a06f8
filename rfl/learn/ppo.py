"""PPO for the residual policy (paper §V): the configuration, TorchRL's GAE, one update.

- :class:`~rfl.config.schemas.PPOConfig`: the ``algo`` group, the hyperparameters with
  documented defaults (the paper gives none); the critic warm-up is the trainer's
  (``scale.critic_warmup_episodes``).
- :func:`advantage_module` / :func:`compute_gae`: TorchRL's :class:`~torchrl.objectives.value.GAE`
  on the *unshifted* path: ``value_network=None``, so the estimator reads the
  values the rollout stored, ``V(o_t)`` under ``state_value`` and ``V(o_{t+1})`` under
  ``("next", "state_value")``, instead of running the critic on the batch and on its
  shifted ``"next"`` copy. With a recurrent critic that re-run would need the LSTM state of
  every step and of every final observation, and TorchRL's shifted path would feed the LSTM
  the next episode's first observation after a reset; the rollout has those values already,
  computed step by step with the right state (``values[t]`` by the step, a truncated
  episode's final value by one more step on its final observation).
- :func:`ppo_update`: ``cfg.epochs`` passes of TorchRL's ``ClipPPOLoss``
  (:class:`rfl.learn.loss.WarmupClipPPOLoss`, Kostrikov's settings, the critic warm-up as a
  loss option) over minibatches of whole episodes (columns of the learner's time-first
  ``(T, B)`` TensorDict), so that the LSTM replays each from its start.

The learner's batch (built by :func:`rfl.learn.batch.episode_batch`), a ``TensorDict`` of batch
size ``(T, B)``, one episode per column padded to the longest:
``observation`` (T, B, D) (and ``pixels`` (T, B, 84, 84, 3) uint8 for vision), ``is_init``
(T, B, 1), ``action`` (T, B, A) raw samples, ``action_log_prob`` (T, B), ``state_value``
(T, B, 1), ``("collector", "mask")`` (T, B) the valid steps, and under ``"next"``:
``reward``, ``done``, ``terminated``, ``truncated``, ``state_value`` (T, B, 1); the GAE
module adds ``advantage`` and ``value_target`` (T, B, 1). Padding steps are ``done`` and
``terminated`` so that no advantage flows back into them.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor, nn
from torchrl.objectives.value import GAE

from rfl.config.schemas import PPOConfig
from rfl.learn.actor_critic import ActorCritic
from rfl.learn.loss import FROZEN_OBJECTIVE_KEY, MASK_KEY, WarmupClipPPOLoss, make_loss
from rfl.learn.modules import VALUE_KEY

ADVANTAGE_KEY = "advantage"
"""The GAE advantages (T, B, 1)."""
VALUE_TARGET_KEY = "value_target"
"""The value targets (T, B, 1): advantages + the values they were computed from."""
LOSS_TERMS = ("loss_objective", "loss_critic", "loss_entropy")
"""The loss's terms, summed in this order (Kostrikov's: policy + value - entropy)."""

# ----------------------------------------------------------------------------------------
# GAE
# ----------------------------------------------------------------------------------------


def advantage_module(gamma: float, lam: float, dtype: torch.dtype = torch.float32) -> GAE:
    """TorchRL's GAE on the unshifted path, for time-first ``(T, B)`` tensordicts.

    ``value_network=None`` (the stored values, see the module docstring), the loop form of
    the recursion (``vectorized=False``: the functional
    ``generalized_advantage_estimate``), gamma and lambda as 0-d tensors of the values'
    ``dtype`` (TorchRL multiplies them with int masks, which with Python floats would round
    them to float32 even for float64 values).
    """
    return GAE(
        gamma=torch.tensor(gamma, dtype=dtype),
        lmbda=torch.tensor(lam, dtype=dtype),
        value_network=None,
        vectorized=False,
        time_dim=0,
        average_gae=False,
        differentiable=False,
    )


def compute_gae(
    rewards: Tensor,
    values: Tensor,
    next_values: Tensor,
    dones: Tensor,
    truncated: Tensor,
    gamma: float,
    lam: float,
) -> tuple[Tensor, Tensor]:
    """Generalized advantage estimates and value targets (Schulman et al. 2016) of tensors,
    through :func:`advantage_module`.

    ``delta_t = r_t + gamma * (1 - terminated_t) * next_values_t - values_t`` and
    ``A_t = delta_t + gamma * lam * (1 - done_t) * A_{t+1}``: a terminated episode (the
    peg inserted, a failure) bootstraps with zero, a truncated one (time limit) with the
    value of its final observation, and no advantage flows across an episode boundary.

    Args:
        rewards: (T, B) rewards of the transitions ``o_t --a_t--> o_{t+1}``.
        values: (T, B) ``V(o_t)``.
        next_values: (T, B) ``V(o_{t+1})``, read wherever the step did not terminate; for
            a truncated step ``o_{t+1}`` is that episode's final observation (not the next
            episode's first), its value computed with the recurrent state after step t.
            Or a bootstrap (B,) ``V(o_T)``, the value of the observation after the last
            step, in which case ``next_values[t] = values[t+1]`` and no step before the
            last may be truncated.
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
    td = TensorDict(
        {
            VALUE_KEY: values.unsqueeze(-1),
            "next": {
                VALUE_KEY: next_values.unsqueeze(-1),
                "reward": rewards.unsqueeze(-1),
                "done": done.unsqueeze(-1),
                "terminated": (done & ~truncated).unsqueeze(-1),
            },
        },
        batch_size=shape,
    )
    advantage_module(gamma, lam, values.dtype)(td)
    return td.get(ADVANTAGE_KEY).squeeze(-1), td.get(VALUE_TARGET_KEY).squeeze(-1)


# ----------------------------------------------------------------------------------------
# Optimiser
# ----------------------------------------------------------------------------------------


ADVANTAGE_EPS = 1e-5
"""Added to the advantages' std before dividing (Kostrikov's PPO)."""


def set_learning_rate(optimizer: torch.optim.Optimizer, lr: float) -> None:
    """Set every parameter group's learning rate (before an update)."""
    for group in optimizer.param_groups:
        group["lr"] = lr


def make_optimizer(model: nn.Module, cfg: PPOConfig) -> torch.optim.Adam:
    """Adam over all the model's parameters with ``cfg.lr`` and ``cfg.adam_eps``.

    The multi-tensor (``foreach``) implementation: the same arithmetic as the per-tensor
    loop that is torch's default on CPU, in a few calls per step instead of ~10 per
    parameter (the same parameters bit for bit, ``tests/learn/test_ppo.py``).
    """
    return torch.optim.Adam(model.parameters(), lr=cfg.lr, eps=cfg.adam_eps, foreach=True)


# ----------------------------------------------------------------------------------------
# Update
# ----------------------------------------------------------------------------------------


def _masked_mean(x: Tensor, w: Tensor) -> Tensor:
    return (x * w).sum() / w.sum().clamp_min(1.0)


def standardize_advantages(advantages: Tensor, valid: Tensor) -> Tensor:
    """Kostrikov's ``(A - mean) / (std + 1e-5)`` over the valid steps, unbiased std.

    Args:
        advantages: (T, B).
        valid: (T, B) float, 1 on the valid steps.
    """
    mu = _masked_mean(advantages, valid)
    n = valid.sum()
    var = ((advantages - mu).pow(2) * valid).sum() / (n - 1.0).clamp_min(1.0)
    return (advantages - mu) / (var.sqrt() + ADVANTAGE_EPS)


def _minibatch_step(
    loss: WarmupClipPPOLoss,
    optimizer: torch.optim.Optimizer,
    params: list[nn.Parameter],
    minibatch: TensorDictBase,
    cfg: PPOConfig,
) -> dict[str, float]:
    """The loss on ``minibatch``, backward, the gradient-norm clip, Adam's step; the step's
    diagnostics (``value_loss``: ``loss_critic`` over ``value_coef``, i.e. ``L_V``)."""
    out = loss(minibatch)
    terms = [t for t in (out.get(k, None) for k in LOSS_TERMS) if t is not None]
    total = terms[0] if terms else torch.zeros(())
    for term in terms[1:]:
        total = total + term
    optimizer.zero_grad(set_to_none=True)
    if total.requires_grad:  # value_coef 0 during the warm-up: nothing to learn
        total.backward()
    grad_norm = nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
    optimizer.step()
    out = out.detach()
    policy_loss = out.get("loss_objective", None)
    if policy_loss is None:
        policy_loss = out.get(FROZEN_OBJECTIVE_KEY)
    critic = out.get("loss_critic", None)
    return {
        "loss": float(total.detach()),
        "policy_loss": float(policy_loss),
        "value_loss": 0.0 if critic is None else float(critic / cfg.value_coef),
        "entropy": float(out.get("entropy")),
        "approx_kl": float(out.get("approx_kl")),
        "clip_fraction": float(out.get("clip_fraction")),
        "grad_norm": float(grad_norm),
    }


def ppo_update(
    model: ActorCritic,
    optimizer: torch.optim.Optimizer,
    batch: TensorDictBase,
    cfg: PPOConfig,
    actor_frozen: bool,
    *,
    generator: torch.Generator,
    loss: WarmupClipPPOLoss | None = None,
) -> dict[str, float]:
    """One PPO update: ``cfg.epochs`` passes over minibatches of whole sequences.

    Each minibatch step is TorchRL's ``ClipPPOLoss`` (:mod:`rfl.learn.loss`, means over
    the valid steps), as Kostrikov's ``PPO.update``:
    ``-min(r A, clip(r, 1 - eps, 1 + eps) A) + value_coef * L_V - entropy_coef H``, then
    backward, the global gradient-norm clip and Adam's step.

    Critic warm-up (``actor_frozen``, paper §V): the loss's critic-only mode; only the
    critic head (``model.critic_head``) is trained, on the value loss alone; the shared
    trunk, the actor head and ``log_std`` get no gradient (None, so Adam skips them).

    Args:
        model: the actor-critic whose TorchRL modules ``loss`` wraps.
        optimizer: over ``model.parameters()`` (see :func:`make_optimizer`).
        batch: the ``(T, B)`` TensorDict of the module docstring, with the advantages.
        cfg: hyperparameters.
        actor_frozen: critic warm-up (the trainer's ``scale.critic_warmup_episodes``).
        generator: RNG of the minibatch shuffle.
        loss: the loss over ``model`` (:func:`rfl.learn.loss.make_loss`); None: made here.

    Returns:
        Metrics averaged over the minibatch steps, named ``train/...``.
    """
    loss = make_loss(model, cfg) if loss is None else loss
    mask = batch.get(MASK_KEY)
    raw_advantages = batch.get(ADVANTAGE_KEY).squeeze(-1)
    returns = batch.get(VALUE_TARGET_KEY).squeeze(-1)
    valid = mask.to(raw_advantages.dtype)
    advantages = raw_advantages
    if cfg.normalize_advantages:  # once, over the whole batch (not per minibatch)
        advantages = standardize_advantages(raw_advantages, valid)
    old_values = returns - raw_advantages
    data = batch.clone(False)
    data.set(ADVANTAGE_KEY, advantages.unsqueeze(-1))
    # V_old of the value clip: returns - advantages, as the hand-written learner before this
    # one had it. It equals the stored rollout value (Kostrikov's value_preds) up to the
    # rounding of A + V; the stored value would change the golden run's results in the 8th
    # digit from its first actor update on.
    data.set(VALUE_KEY, old_values.unsqueeze(-1))

    params = list(model.parameters())
    num_sequences = int(batch.batch_size[1])
    n_mb = min(cfg.num_minibatches, num_sequences)
    sums: dict[str, float] = {}
    n_steps = 0
    epochs_run = 0
    model.train()
    loss.critic_only = actor_frozen
    try:
        for _ in range(cfg.epochs):
            epochs_run += 1
            epoch_kl = 0.0
            perm = torch.randperm(num_sequences, generator=generator)
            chunks = perm.tensor_split(n_mb)
            for idx in chunks:
                step = _minibatch_step(loss, optimizer, params, data[:, idx], cfg)
                for name, value in step.items():
                    sums[f"train/{name}"] = sums.get(f"train/{name}", 0.0) + value
                epoch_kl += step["approx_kl"] / len(chunks)
                n_steps += 1
            if cfg.target_kl is not None and epoch_kl > cfg.target_kl:
                break
    finally:
        loss.critic_only = False

    metrics = {k: v / max(n_steps, 1) for k, v in sums.items()}
    with torch.no_grad():
        ret_var = _masked_mean((returns - _masked_mean(returns, valid)).pow(2), valid)
        res = returns - old_values  # the (unnormalised) advantages
        res_var = _masked_mean((res - _masked_mean(res, valid)).pow(2), valid)
        explained = 1.0 - float(res_var) / float(ret_var) if float(ret_var) > 0 else math.nan
        metrics["train/explained_variance"] = explained
        metrics["train/std"] = float(model.actor_log_std.exp().mean())
    metrics["train/actor_frozen"] = float(actor_frozen)
    metrics["train/epochs"] = float(epochs_run)
    metrics["train/minibatch_steps"] = float(n_steps)
    return metrics
