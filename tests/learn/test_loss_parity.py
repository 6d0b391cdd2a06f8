"""Parity: TorchRL's ClipPPOLoss (rfl.learn.loss) against the hand-written PPO loss it replaced.

The reference below is the former learner's minibatch loss (Kostrikov's ``PPO.update``), on
the plain model's ``evaluate_sequence``. On a fixed batch of padded episodes, with ratios
and value predictions beyond their clip ranges, the TorchRL loss and its gradients equal it
bit for bit with Kostrikov's coefficients (entropy 0, value 0.5). With other coefficients
they differ by rounding only (<= 1e-6): TorchRL weights each step's term before the mean,
the reference weighted the mean.
"""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from rfl.learn.loss import FROZEN_OBJECTIVE_KEY, MASK_KEY, make_loss
from rfl.learn.models import RecurrentActorCritic, VisionActorCritic, entropy, log_prob
from rfl.learn.modules import (
    ACTION_KEY,
    IS_INIT_KEY,
    LOG_PROB_KEY,
    OBSERVATION_KEY,
    PIXELS_KEY,
    VALUE_KEY,
)
from rfl.learn.ppo import ADVANTAGE_KEY, VALUE_TARGET_KEY, PPOConfig, standardize_advantages

T, B, OBS_DIM, ACTION_DIM = 12, 5, 14, 4
IMAGE = (36, 36, 3)


def _masked_mean(x, w):
    return (x * w).sum() / w.sum().clamp_min(1.0)


def reference_loss(model, batch: dict, cfg: PPOConfig, frozen: bool) -> dict:
    """The hand-written minibatch loss of the former learner (one minibatch: the batch)."""
    w = batch["mask"].float()
    keep = {id(p) for p in model.critic_head.parameters()}
    saved = [(p, p.requires_grad) for p in model.parameters()]
    if frozen:  # only the critic head learns
        for p, _ in saved:
            p.requires_grad_(id(p) in keep)
    try:
        mean, log_std, values = model.evaluate_sequence(
            batch["obs"], model.initial_state(B), batch["starts"]
        )
    finally:
        for p, flag in saved:
            p.requires_grad_(flag)
    value_error = (values - batch["returns"]).pow(2)
    if cfg.clip_value_loss:
        old = batch["old_values"]
        clipped = old + (values - old).clamp(-cfg.clip_epsilon, cfg.clip_epsilon)
        value_error = torch.max(value_error, (clipped - batch["returns"]).pow(2))
    value_loss = _masked_mean(value_error, w)
    log_ratio = log_prob(mean, log_std, batch["actions"]) - batch["log_probs"]
    ratio = log_ratio.exp()
    adv = batch["advantages"]
    surrogate = torch.min(
        ratio * adv, ratio.clamp(1.0 - cfg.clip_epsilon, 1.0 + cfg.clip_epsilon) * adv
    )
    policy_loss = -_masked_mean(surrogate, w)
    ent = _masked_mean(entropy(log_std), w)
    if frozen:
        loss = cfg.value_coef * value_loss
    else:
        loss = policy_loss + cfg.value_coef * value_loss - cfg.entropy_coef * ent
    with torch.no_grad():
        kl = _masked_mean((ratio - 1.0) - log_ratio, w)
        clip_fraction = _masked_mean(((ratio - 1.0).abs() > cfg.clip_epsilon).float(), w)
    return {
        "loss": loss,
        "policy_loss": policy_loss.detach(),
        "value_loss": value_loss.detach(),
        "entropy": ent.detach(),
        "approx_kl": kl,
        "clip_fraction": clip_fraction,
    }


def _model(kind: str, privileged: int):
    torch.manual_seed(0)
    if kind == "vision":
        model = VisionActorCritic(
            OBS_DIM, ACTION_DIM, IMAGE, latent=16, hidden=32, privileged_dim=privileged
        )
    else:
        model = RecurrentActorCritic(
            OBS_DIM, ACTION_DIM, hidden=32, lstm_hidden=32, privileged_dim=privileged
        )
    model.obs_norm.enabled = True
    with torch.no_grad():  # a policy away from zero, and observation statistics
        torch.nn.init.normal_(model.actor_head[2].weight, std=0.5)
        model.obs_norm.update(3.0 * torch.randn(200, OBS_DIM))
    return model


def _batch(model, kind: str) -> tuple[TensorDict, dict]:
    """Padded episodes whose stored log-probs and values sit off the current policy's."""
    g = torch.Generator().manual_seed(1)
    lengths = torch.tensor([T, 3, 7, 1, 10])
    mask = torch.arange(T)[:, None] < lengths[None]
    obs = torch.randn(T, B, OBS_DIM, generator=g) * mask[..., None]
    pixels = torch.randint(0, 256, (T, B, *IMAGE), generator=g, dtype=torch.uint8)
    starts = torch.zeros(T, B, dtype=torch.bool)
    starts[0] = True
    plain_obs = {"pixels": pixels, "state": obs} if kind == "vision" else obs
    with torch.no_grad():
        mean, log_std, values = model.evaluate_sequence(plain_obs, model.initial_state(B), starts)
    log_std = log_std.detach()  # an expanded parameter keeps requires_grad under no_grad
    actions = (mean + log_std.exp() * torch.randn(mean.shape, generator=g)) * mask[..., None]
    # Stored log-probs up to +-0.6 away: ratios in ~[0.55, 1.8], the clip binds both ways.
    log_probs = log_prob(mean, log_std, actions) + 0.6 * (2 * torch.rand(T, B, generator=g) - 1)
    old_values = values + 0.4 * torch.randn(T, B, generator=g)  # the value clip binds too
    returns = values + torch.randn(T, B, generator=g)
    raw = returns - old_values
    advantages = standardize_advantages(raw, mask.float())
    td = TensorDict(
        {
            OBSERVATION_KEY: obs,
            IS_INIT_KEY: starts.unsqueeze(-1),
            ACTION_KEY: actions,
            LOG_PROB_KEY: log_probs * mask,
            VALUE_KEY: old_values.unsqueeze(-1),
            MASK_KEY: mask,
            ADVANTAGE_KEY: advantages.unsqueeze(-1),
            VALUE_TARGET_KEY: returns.unsqueeze(-1),
        },
        batch_size=(T, B),
    )
    if kind == "vision":
        td.set(PIXELS_KEY, pixels)
    reference = {
        "obs": plain_obs,
        "starts": starts,
        "mask": mask,
        "actions": actions,
        "log_probs": log_probs * mask,
        "old_values": old_values,
        "returns": returns,
        "advantages": advantages,
    }
    return td, reference


def _grads(model) -> list[torch.Tensor | None]:
    grads = [None if p.grad is None else p.grad.clone() for p in model.parameters()]
    model.zero_grad(set_to_none=True)
    return grads


KOSTRIKOV = (0.0, 0.5)


@pytest.mark.parametrize("kind", ["recurrent", "vision"])
@pytest.mark.parametrize("privileged", [0, 3])
@pytest.mark.parametrize("frozen", [False, True])
@pytest.mark.parametrize("clip_value", [True, False])
@pytest.mark.parametrize("coefs", [KOSTRIKOV, (0.01, 0.7)])
def test_torchrl_loss_and_gradients_equal_the_hand_written_ones(
    kind, privileged, frozen, clip_value, coefs
):
    model = _model(kind, privileged)
    cfg = PPOConfig(entropy_coef=coefs[0], value_coef=coefs[1], clip_value_loss=clip_value)
    td, batch = _batch(model, kind)
    ref = reference_loss(model, batch, cfg, frozen)
    ref["loss"].backward()
    ref_grads = _grads(model)

    loss = make_loss(model, cfg)
    loss.critic_only = frozen
    out = loss(td)
    terms = [out.get(k, None) for k in ("loss_objective", "loss_critic", "loss_entropy")]
    total = terms[1] if frozen else terms[0] + terms[1] + terms[2]
    total.backward()
    grads = _grads(model)
    policy = out[FROZEN_OBJECTIVE_KEY] if frozen else out["loss_objective"]
    got = {
        "loss": total.detach(),
        "policy_loss": policy,
        "value_loss": out["loss_critic"] / cfg.value_coef,
        "entropy": out["entropy"],
        "approx_kl": out["approx_kl"],
        "clip_fraction": out["clip_fraction"],
    }
    assert 0.1 < float(ref["clip_fraction"]) < 0.9  # the surrogate's clip binds
    exact = coefs == KOSTRIKOV
    for name, value in got.items():
        if exact:
            assert torch.equal(value, ref[name].detach()), name
        else:
            torch.testing.assert_close(value, ref[name].detach(), atol=1e-6, rtol=1e-6)
    names = [name for name, _ in model.named_parameters()]
    for name, g, r in zip(names, grads, ref_grads, strict=True):
        if frozen and not name.startswith("critic_head"):
            assert g is None and r is None, name  # only the critic head learns
            continue
        assert g is not None and r is not None, name
        if exact:
            assert torch.equal(g, r), name
        else:
            torch.testing.assert_close(g, r, atol=1e-6, rtol=1e-5)
    assert all(p.requires_grad for p in model.parameters())  # restored after the warm-up
