"""The PPO loss: TorchRL's ``ClipPPOLoss`` with the critic warm-up as an option (paper §V).

:class:`WarmupClipPPOLoss` is :class:`torchrl.objectives.ClipPPOLoss` configured as
Kostrikov's pytorch-a2c-ppo-acktr (the implementation the paper used), over the learner's
``(T, B)`` batches of whole episodes (:mod:`rfl.learn.modules`):

- surrogate ``-min(r A, clip(r, 1 - eps, 1 + eps) A)``, ``r = exp(log_prob - old_log_prob)``
  (TorchRL clips ``log r`` to ``[log(1 - eps), log(1 + eps)]``; for the default 0.2 the
  float32 ``exp`` of those bounds is exactly 0.8 and 1.2, so the clipped terms equal those of
  a clip of ``r``: tests/learn/test_loss_parity.py);
- value loss ``critic_coeff * max((V - R)^2, (V_clip - R)^2)``, ``V_clip = V_old +
  clip(V - V_old, -eps, eps)`` (``loss_critic_type="l2"``, ``clip_value``; no 0.5 factor:
  Kostrikov's ``value_loss_coef`` is the only weight);
- entropy bonus ``-entropy_coeff * H``;
- no advantage normalisation in the loss (``normalize_advantage=False``): the learner
  standardises the advantages once per update over the whole batch
  (:func:`rfl.learn.ppo.standardize_advantages`), as Kostrikov does, not per minibatch;
- every term is a mean over the valid (not padding) steps: TorchRL's loss mask,
  :data:`MASK_KEY` (``("collector", "mask")``, the key TorchRL's padded slice sampler
  writes).

Added here: the **critic warm-up** (``critic_only``, paper §V: "the first 50 episodes only
learn the critic"): the forward runs with every parameter but the critic head's
``requires_grad`` off, so the loss's graph reaches the critic head only; the policy terms
are still computed, as diagnostics, under :data:`FROZEN_OBJECTIVE_KEY` and
:data:`FROZEN_ENTROPY_KEY` instead of ``loss_objective`` and ``loss_entropy``, so that the
sum of the ``loss_*`` entries is the critic's loss in both modes. Training the trunk by the
value loss would change the actor's features, hence its actions: the warm-up keeps the
policy exactly the plain controller (tested). And the diagnostics of ``learner.csv`` over
the valid steps: ``approx_kl`` (Schulman's ``(r - 1) - log r``), ``clip_fraction``
(``|r - 1| > eps``) and ``entropy`` replace TorchRL's unmasked ones.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager, nullcontext

import torch
from tensordict import TensorDictBase
from torch import Tensor
from torchrl.objectives import ClipPPOLoss

from rfl.learn.actor_critic import ActorCritic
from rfl.learn.modules import ACTION_KEY, LOG_PROB_KEY, VALUE_KEY, actor_value_operator

MASK_KEY = ("collector", "mask")
"""(T, B) bool: the valid (not padding) steps of a batch; the loss averages over them."""

FROZEN_OBJECTIVE_KEY = "frozen_objective"
"""The surrogate's value during the critic warm-up (a diagnostic, no gradient)."""

FROZEN_ENTROPY_KEY = "frozen_entropy"
"""The entropy term's value during the critic warm-up (a diagnostic, no gradient)."""


class WarmupClipPPOLoss(ClipPPOLoss):
    """``ClipPPOLoss`` (Kostrikov's settings) with a critic-only mode (module docstring).

    Args:
        actor_network: the policy operator (trunk + probabilistic actor).
        critic_network: the value head alone (it reads the trunk's output that the actor's
            pass leaves in the tensordict: one trunk pass per call).
        clip_epsilon: surrogate clip range (and the value clip range with ``clip_value``).
        critic_coeff: weight of the value loss (Kostrikov's ``value_loss_coef``).
        entropy_coeff: weight of the entropy bonus.
        clip_value: clip the value prediction as above (else plain ``(V - R)^2``).

    Attributes:
        critic_only: the critic warm-up (set it before each call; False by default).
    """

    def __init__(
        self,
        actor_network,
        critic_network,
        *,
        clip_epsilon: float,
        critic_coeff: float,
        entropy_coeff: float,
        clip_value: bool,
    ) -> None:
        super().__init__(
            actor_network,
            critic_network,
            clip_epsilon=clip_epsilon,
            critic_coeff=critic_coeff,
            entropy_coeff=entropy_coeff,
            entropy_bonus=True,
            loss_critic_type="l2",
            normalize_advantage=False,
            clip_value=bool(clip_value),
            functional=False,  # the modules' own parameters, which the optimiser holds
            log_explained_variance=False,  # the learner reports it once per update
        )
        self.set_keys(action=ACTION_KEY, sample_log_prob=LOG_PROB_KEY, value=VALUE_KEY)
        self.loss_mask_key = MASK_KEY
        self.critic_only = False
        self._seen: dict[str, Tensor] = {}

    # ---- hooks: keep the per-step log-weights and entropies for the masked diagnostics ----

    def _log_weight(self, tensordict: TensorDictBase, adv_shape: torch.Size):
        out = super()._log_weight(tensordict, adv_shape)
        self._seen["log_weight"] = out[0].detach()
        return out

    def _get_entropy(self, dist, adv_shape: torch.Size):
        entropy = super()._get_entropy(dist, adv_shape)
        self._seen["entropy"] = entropy.detach()
        return entropy

    @contextmanager
    def _critic_head_only(self) -> Iterator[None]:
        """``requires_grad`` off for every parameter but the critic head's (then restored)."""
        keep = {id(p) for p in self.critic_network.parameters()}
        saved = [(p, p.requires_grad) for p in self.parameters()]
        try:
            for p, _ in saved:
                if id(p) not in keep:
                    p.requires_grad_(False)
            yield
        finally:
            for p, flag in saved:
                p.requires_grad_(flag)

    def _masked_mean(self, x: Tensor, tensordict: TensorDictBase) -> Tensor:
        return self._reduce_loss(x, tensordict).squeeze(-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """The loss terms of a (T, B) batch (see the module docstring).

        Returns:
            A tensordict: ``loss_objective``, ``loss_critic``, ``loss_entropy`` (or the two
            frozen diagnostics), ``approx_kl``, ``clip_fraction``, ``entropy`` and
            TorchRL's other logs (``ESS``, ``kl_approx``, ``max_ratio``, ...), all scalars.
        """
        self._seen = {}
        with self._critic_head_only() if self.critic_only else nullcontext():
            out = super().forward(tensordict)
        with torch.no_grad():
            log_weight = self._seen.pop("log_weight")
            ratio = log_weight.exp()
            out.set("approx_kl", self._masked_mean((ratio - 1.0) - log_weight, tensordict))
            clipped = (ratio - 1.0).abs() > self.clip_epsilon
            out.set("clip_fraction", self._masked_mean(clipped.to(ratio.dtype), tensordict))
            out.set("entropy", self._masked_mean(self._seen.pop("entropy"), tensordict))
        if self.critic_only:
            out.rename_key_("loss_objective", FROZEN_OBJECTIVE_KEY)
            out.rename_key_("loss_entropy", FROZEN_ENTROPY_KEY)
        return out


def make_loss(model: ActorCritic, cfg) -> WarmupClipPPOLoss:
    """The loss over ``model``'s TorchRL modules (:func:`rfl.learn.modules.actor_value_operator`)
    with the hyperparameters of ``cfg`` (a :class:`rfl.learn.ppo.PPOConfig`)."""
    operator = actor_value_operator(model)
    return WarmupClipPPOLoss(
        operator.get_policy_operator(),
        operator.get_value_head(),
        clip_epsilon=cfg.clip_epsilon,
        critic_coeff=cfg.value_coef,
        entropy_coeff=cfg.entropy_coef,
        clip_value=cfg.clip_value_loss,
    )
