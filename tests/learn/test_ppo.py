"""PPO: TorchRL's GAE against a hand computation, the update on a bandit, critic warm-up,
determinism, padding, the clipped value loss."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from rfl.errors import ConfigError
from rfl.learn.loss import MASK_KEY
from rfl.learn.models import RecurrentActorCritic, log_prob, sample_action
from rfl.learn.modules import ACTION_KEY, IS_INIT_KEY, LOG_PROB_KEY, OBSERVATION_KEY
from rfl.learn.ppo import (
    ADVANTAGE_KEY,
    VALUE_TARGET_KEY,
    PPOConfig,
    compute_gae,
    make_optimizer,
    ppo_update,
)


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


# ----------------------------------------------------------------------------------------
# GAE
# ----------------------------------------------------------------------------------------


def reference_gae(rewards, values, next_values, dones, truncated, gamma, lam):
    """Plain loops over (T, B), straight from the definition."""
    T, B = rewards.shape
    adv = torch.zeros(T, B, dtype=torch.float64)
    for b in range(B):
        running = 0.0
        for t in reversed(range(T)):
            terminated = bool(dones[t, b]) and not bool(truncated[t, b])
            bootstrap = 0.0 if terminated else float(next_values[t, b])
            delta = float(rewards[t, b]) + gamma * bootstrap - float(values[t, b])
            carry = 0.0 if bool(dones[t, b]) else gamma * lam * running
            running = delta + carry
            adv[t, b] = running
    return adv, adv + values.to(torch.float64)


GAMMA, LAM = 0.9, 0.8
F64 = torch.float64
# Column 0: terminated at t=1 (its next value 3.0 must be ignored), truncated at t=3 (it
# bootstraps with its final observation's value 0.7). Column 1: no episode end.
REWARDS = torch.tensor([[1.0, 0.0], [0.0, 0.0], [2.0, 0.0], [1.0, 1.0]], dtype=F64)
VALUES = torch.tensor([[0.5, 0.1], [1.0, 0.2], [0.2, 0.3], [0.4, 0.4]], dtype=F64)
NEXT_VALUES = torch.tensor([[1.0, 0.2], [3.0, 0.3], [0.4, 0.4], [0.7, 0.5]], dtype=F64)
DONES = torch.tensor([[False, False], [True, False], [False, False], [True, False]])
TRUNCATED = torch.tensor([[False, False], [False, False], [False, False], [True, False]])
# By hand, gamma * lam = 0.72:
#   col 0: d3 = 1 + 0.9*0.7 - 0.4 = 1.23                A3 = 1.23
#          d2 = 2 + 0.9*0.4 - 0.2 = 2.16                A2 = 2.16 + 0.72*1.23 = 3.0456
#          d1 = 0 + 0 - 1.0 = -1.0 (terminated)         A1 = -1.0 (done: no carry)
#          d0 = 1 + 0.9*1.0 - 0.5 = 1.4                 A0 = 1.4 + 0.72*(-1.0) = 0.68
#   col 1: d3 = 1 + 0.45 - 0.4 = 1.05                   A3 = 1.05
#          d2 = 0.36 - 0.3 = 0.06                       A2 = 0.06 + 0.72*1.05 = 0.816
#          d1 = 0.27 - 0.2 = 0.07                       A1 = 0.07 + 0.72*0.816 = 0.65752
#          d0 = 0.18 - 0.1 = 0.08                       A0 = 0.08 + 0.72*0.65752 = 0.5534144
HAND_ADV = torch.tensor(
    [[0.68, 0.5534144], [-1.0, 0.65752], [3.0456, 0.816], [1.23, 1.05]], dtype=torch.float64
)
HAND_RET = torch.tensor(
    [[1.18, 0.6534144], [0.0, 0.85752], [3.2456, 1.116], [1.63, 1.45]], dtype=torch.float64
)


def test_gae_matches_hand_computation() -> None:
    adv, ret = compute_gae(REWARDS, VALUES, NEXT_VALUES, DONES, TRUNCATED, GAMMA, LAM)
    assert adv.shape == ret.shape == (4, 2)
    torch.testing.assert_close(adv, HAND_ADV, atol=1e-12, rtol=0)
    torch.testing.assert_close(ret, HAND_RET, atol=1e-12, rtol=0)
    adv32, _ = compute_gae(  # float32, as from the networks
        REWARDS.float(), VALUES.float(), NEXT_VALUES.float(), DONES, TRUNCATED, GAMMA, LAM
    )
    torch.testing.assert_close(adv32.double(), HAND_ADV, atol=1e-6, rtol=0)
    torch.testing.assert_close(ret, adv + VALUES)

    ref_adv, ref_ret = reference_gae(REWARDS, VALUES, NEXT_VALUES, DONES, TRUNCATED, GAMMA, LAM)
    torch.testing.assert_close(ref_adv, HAND_ADV, atol=1e-12, rtol=0)
    torch.testing.assert_close(ref_ret, HAND_RET, atol=1e-12, rtol=0)


def test_gae_with_bootstrap_value() -> None:
    # Column 1 has next_values[t] = values[t+1] and a bootstrap 0.5 after the last step.
    adv, ret = compute_gae(
        REWARDS[:, 1:],
        VALUES[:, 1:],
        torch.tensor([0.5], dtype=F64),
        DONES[:, 1:],
        TRUNCATED[:, 1:],
        0.9,
        0.8,
    )
    torch.testing.assert_close(adv, HAND_ADV[:, 1:], atol=1e-12, rtol=0)
    torch.testing.assert_close(ret, adv + VALUES[:, 1:])
    # A truncation before the last step needs the final observation's value: refused.
    truncated = torch.tensor([[True], [False], [False], [False]])
    with pytest.raises(ValueError, match="truncated"):
        compute_gae(REWARDS[:, :1], VALUES[:, :1], VALUES[0, :1], truncated, truncated, 0.9, 0.8)


def test_gae_matches_reference_on_random_data() -> None:
    g = _gen(0)
    T, B = 30, 5
    rewards = torch.randn(T, B, generator=g)
    values = torch.randn(T, B, generator=g)
    next_values = torch.randn(T, B, generator=g)
    dones = torch.rand(T, B, generator=g) < 0.15
    truncated = dones & (torch.rand(T, B, generator=g) < 0.5)
    adv, ret = compute_gae(rewards, values, next_values, dones, truncated, 0.99, 0.95)
    ref_adv, ref_ret = reference_gae(rewards, values, next_values, dones, truncated, 0.99, 0.95)
    torch.testing.assert_close(adv.double(), ref_adv, atol=1e-5, rtol=0)
    torch.testing.assert_close(ret.double(), ref_ret, atol=1e-5, rtol=0)


# ----------------------------------------------------------------------------------------
# Config
# ----------------------------------------------------------------------------------------


def test_config_defaults_and_validation() -> None:
    cfg = PPOConfig()  # Kostrikov's MuJoCo command and his implementation's defaults
    assert (cfg.gamma, cfg.gae_lambda, cfg.clip_epsilon, cfg.epochs) == (0.99, 0.95, 0.2, 10)
    assert (cfg.lr, cfg.num_minibatches, cfg.lr_schedule) == (3e-4, 32, "linear")
    assert (cfg.entropy_coef, cfg.value_coef, cfg.adam_eps, cfg.max_grad_norm) == (
        0.0,
        0.5,
        1e-5,
        0.5,
    )
    assert cfg.clip_value_loss and cfg.normalize_observations and cfg.normalize_returns
    with pytest.raises(ConfigError, match=r"algo\.gamma"):
        PPOConfig(gamma=1.5)
    with pytest.raises(ConfigError, match=r"algo\.num_minibatches"):
        PPOConfig(num_minibatches=0)
    with pytest.raises(ConfigError, match=r"algo\.target_kl"):
        PPOConfig(target_kl=-1.0)
    with pytest.raises(ConfigError, match=r"algo\.lr_schedule"):
        PPOConfig(lr_schedule="cosine")


def test_learning_rate_schedules() -> None:
    constant = PPOConfig(lr=1e-3, lr_schedule="constant")
    assert [constant.learning_rate(p) for p in (0.0, 0.5, 1.0)] == [1e-3] * 3
    linear = PPOConfig(lr=1e-3, lr_schedule="linear")
    assert linear.learning_rate(0.0) == pytest.approx(1e-3)
    assert linear.learning_rate(0.25) == pytest.approx(7.5e-4)
    assert linear.learning_rate(1.0) == 0.0 and linear.learning_rate(1.5) == 0.0


# ----------------------------------------------------------------------------------------
# Update
# ----------------------------------------------------------------------------------------

OBS_DIM = 3


def _batch(obs, actions, log_probs, advantages, returns, starts, mask=None) -> TensorDict:
    """The learner's (T, B) TensorDict (:mod:`rfl.learn.ppo`) with its advantages."""
    shape = log_probs.shape
    return TensorDict(
        {
            OBSERVATION_KEY: obs,
            IS_INIT_KEY: starts.unsqueeze(-1),
            ACTION_KEY: actions,
            LOG_PROB_KEY: log_probs,
            MASK_KEY: torch.ones(shape, dtype=torch.bool) if mask is None else mask,
            ADVANTAGE_KEY: advantages.unsqueeze(-1),
            VALUE_TARGET_KEY: returns.unsqueeze(-1),
        },
        batch_size=shape,
    )


def _bandit_batch(model: RecurrentActorCritic, n: int, gen: torch.Generator) -> TensorDict:
    """``n`` one-step episodes: reward 1 where the (clipped) action's first dim is > 0."""
    obs = torch.randn(1, n, OBS_DIM, generator=gen)
    state = model.initial_state(n)
    starts = torch.ones(1, n, dtype=torch.bool)
    mean, log_std, value, _ = model.step(obs[0], state, starts[0])
    action = sample_action(mean, log_std, gen)
    reward = (action[:, 0].clamp(-1, 1) > 0).float()
    ones = torch.ones(1, n, dtype=torch.bool)
    adv, ret = compute_gae(
        reward[None], value[None], torch.zeros(1, n), ones, ~ones, gamma=0.99, lam=0.95
    )
    return _batch(obs, action[None], log_prob(mean, log_std, action)[None], adv, ret, starts)


def _probe(model: RecurrentActorCritic) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    obs = torch.randn(16, OBS_DIM, generator=_gen(99))
    mean, log_std, value, _ = model.step(obs, model.initial_state(16))
    return mean, log_std, value


def test_update_moves_the_policy_toward_reward() -> None:
    torch.manual_seed(0)
    # Exploration std e^-1 = 0.37: the clipped steps move the mean by about that much.
    model = RecurrentActorCritic(OBS_DIM, 1, hidden=32, lstm_hidden=32, init_log_std=-1.0)
    cfg = PPOConfig(lr=3e-3, epochs=4, num_minibatches=4)
    opt = make_optimizer(model, cfg)
    gen = _gen(1)
    mean0, _, _ = _probe(model)
    assert torch.equal(mean0, torch.zeros_like(mean0))
    for _ in range(10):
        metrics = ppo_update(
            model, opt, _bandit_batch(model, 128, gen), cfg, actor_frozen=False, generator=gen
        )
    mean1, _, _ = _probe(model)
    assert mean1.mean() > 0.3, mean1.mean()  # ~0.6 for seeds 0-2
    assert torch.all(mean1 > 0)
    assert metrics["train/minibatch_steps"] == 4 * 4
    assert metrics["train/actor_frozen"] == 0.0
    assert all(torch.isfinite(torch.tensor(v)) for v in metrics.values())


def test_warmup_updates_only_the_critic() -> None:
    torch.manual_seed(0)
    model = RecurrentActorCritic(OBS_DIM, 2, hidden=32, lstm_hidden=32)
    with torch.no_grad():  # a policy that is not all zero, to make the check meaningful
        torch.nn.init.normal_(model.actor_head[2].weight, std=0.5)
    # The unclipped value loss: a clipped one moves the values 0.2 an update at most.
    cfg = PPOConfig(lr=3e-3, epochs=4, num_minibatches=4, clip_value_loss=False)
    opt = make_optimizer(model, cfg)
    gen = _gen(2)
    batch = _bandit_batch(model, 256, gen)
    mean0, log_std0, value0 = _probe(model)
    before = {name: p.detach().clone() for name, p in model.named_parameters()}

    @torch.no_grad()
    def value_loss() -> float:
        obs, starts = batch[OBSERVATION_KEY], batch[IS_INIT_KEY].squeeze(-1)
        _, _, values = model.evaluate_sequence(obs, model.initial_state(256), starts)
        return float(0.5 * (values - batch[VALUE_TARGET_KEY].squeeze(-1)).pow(2).mean())

    loss0 = value_loss()
    for _ in range(5):
        metrics = ppo_update(model, opt, batch, cfg, actor_frozen=True, generator=gen)
    mean1, log_std1, value1 = _probe(model)
    assert torch.equal(mean1, mean0) and torch.equal(log_std1, log_std0)
    assert not torch.equal(value1, value0)
    assert value_loss() < 0.5 * loss0
    assert metrics["train/actor_frozen"] == 1.0
    for name, p in model.named_parameters():
        changed = not torch.equal(p.detach(), before[name])
        assert changed == name.startswith("critic_head"), name
        assert p.requires_grad  # restored after the update

    # After the warm-up the actor learns again.
    ppo_update(model, opt, batch, cfg, actor_frozen=False, generator=gen)
    mean2, _, _ = _probe(model)
    assert not torch.equal(mean2, mean0)


def _sequence_batch(model: RecurrentActorCritic, gen: torch.Generator) -> TensorDict:
    """6 streams of 8 steps with resets mid-sequence and padding at the end of two columns."""
    T, B = 8, 6
    obs = torch.randn(T, B, OBS_DIM, generator=gen)
    starts = torch.rand(T, B, generator=gen) < 0.2
    starts[0] = True
    state = model.initial_state(B)
    means, log_stds, values, actions = [], [], [], []
    for t in range(T):
        mean, log_std, value, state = model.step(obs[t], state, starts[t])
        means.append(mean)
        log_stds.append(log_std)
        values.append(value)
        actions.append(sample_action(mean, log_std, gen))
    mean, log_std, value, action = map(torch.stack, (means, log_stds, values, actions))
    rewards = -action.pow(2).sum(-1)
    dones = torch.cat([starts[1:], torch.zeros(1, B, dtype=torch.bool)])
    adv, ret = compute_gae(
        rewards, value, torch.zeros(B), dones, torch.zeros_like(dones), 0.99, 0.95
    )
    mask = torch.ones(T, B, dtype=torch.bool)
    mask[6:, 4:] = False
    return _batch(obs, action, log_prob(mean, log_std, action), adv, ret, starts, mask)


def _train(seed: int) -> dict[str, torch.Tensor]:
    torch.manual_seed(seed)
    model = RecurrentActorCritic(OBS_DIM, 2, hidden=16, lstm_hidden=16)
    cfg = PPOConfig(epochs=4, num_minibatches=3)
    opt = make_optimizer(model, cfg)
    gen = _gen(seed)
    for _ in range(2):
        batch = _sequence_batch(model, gen)
        metrics = ppo_update(model, opt, batch, cfg, actor_frozen=False, generator=gen)
        assert metrics["train/minibatch_steps"] == 4 * 3
        assert all(torch.isfinite(torch.tensor(v)) for v in metrics.values())
    return {name: p.detach().clone() for name, p in model.state_dict().items()}


def test_updates_are_deterministic() -> None:
    a, b, c = _train(5), _train(5), _train(6)
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_first_epoch_ratio_is_one_and_padding_is_ignored() -> None:
    torch.manual_seed(3)
    model = RecurrentActorCritic(OBS_DIM, 2, hidden=16, lstm_hidden=16)
    batch = _sequence_batch(model, _gen(4))
    obs, starts = batch[OBSERVATION_KEY], batch[IS_INIT_KEY].squeeze(-1)
    mean, log_std, _ = model.evaluate_sequence(obs, model.initial_state(6), starts)
    # The learner's replay gives the rollout's log-probs: the first PPO ratio is exactly ~1.
    torch.testing.assert_close(
        log_prob(mean, log_std, batch[ACTION_KEY]).detach(),
        batch[LOG_PROB_KEY],
        atol=1e-5,
        rtol=0,
    )
    # Garbage in padded steps changes nothing.
    cfg = PPOConfig(epochs=1, num_minibatches=1)
    results = []
    pad = ~batch[MASK_KEY].unsqueeze(-1)
    for fill in (0.0, 1e3):
        torch.manual_seed(3)
        m = RecurrentActorCritic(OBS_DIM, 2, hidden=16, lstm_hidden=16)
        b = batch.clone()
        for key in (ADVANTAGE_KEY, VALUE_TARGET_KEY):
            b.set(key, torch.where(pad, fill, batch[key]))
        ppo_update(m, make_optimizer(m, cfg), b, cfg, actor_frozen=False, generator=_gen(0))
        results.append([p.detach().clone() for p in m.parameters()])
    for p, q in zip(*results, strict=True):
        torch.testing.assert_close(p, q, atol=1e-6, rtol=0)


@pytest.mark.parametrize("clip", [True, False])
def test_the_value_loss_is_kostrikovs_clipped_squared_error(clip: bool) -> None:
    torch.manual_seed(3)
    model = RecurrentActorCritic(OBS_DIM, 2, hidden=16, lstm_hidden=16)
    batch = _sequence_batch(model, _gen(4))
    obs, starts = batch[OBSERVATION_KEY], batch[IS_INIT_KEY].squeeze(-1)
    with torch.no_grad():
        _, _, values = model.evaluate_sequence(obs, model.initial_state(6), starts)
    # Rollout values 0.5 below the current ones, targets 1 above: the clip binds.
    old_values = values - 0.5
    returns = values + 1.0
    batch.set(VALUE_TARGET_KEY, returns.unsqueeze(-1))
    batch.set(ADVANTAGE_KEY, (returns - old_values).unsqueeze(-1))
    cfg = PPOConfig(epochs=1, num_minibatches=1, lr=1e-12, clip_value_loss=clip)
    metrics = ppo_update(
        model, make_optimizer(model, cfg), batch, cfg, actor_frozen=False, generator=_gen(5)
    )
    w = batch[MASK_KEY].float()
    unclipped = (values - returns).pow(2)
    clipped_values = old_values + (values - old_values).clamp(-0.2, 0.2)
    expected = torch.max(unclipped, (clipped_values - returns).pow(2)) if clip else unclipped
    assert metrics["train/value_loss"] == pytest.approx(float((expected * w).sum() / w.sum()))
    # (1.0)^2 unclipped, (1.3)^2 with the clipped prediction 0.3 below the current value.
    assert metrics["train/value_loss"] == pytest.approx(1.69 if clip else 1.0, rel=1e-5)


def test_the_optimizer_is_the_per_tensor_adam_bit_for_bit() -> None:
    cfg = PPOConfig(lr=3e-3, epochs=2, num_minibatches=4)
    results = []
    for optimizer in (make_optimizer, lambda m, c: torch.optim.Adam(
        m.parameters(), lr=c.lr, eps=c.adam_eps, foreach=False
    )):  # fmt: skip
        torch.manual_seed(0)
        model = RecurrentActorCritic(OBS_DIM, 2, hidden=32, lstm_hidden=32)
        opt = optimizer(model, cfg)
        gen = _gen(7)
        for frozen in (True, False, False):  # the warm-up leaves the actor's grads None
            batch = _bandit_batch(model, 64, gen)
            ppo_update(model, opt, batch, cfg, actor_frozen=frozen, generator=gen)
        results.append([p.detach().clone() for p in model.parameters()])
    assert opt.defaults["foreach"] is False
    for foreach, per_tensor in zip(*results, strict=True):
        assert torch.equal(foreach, per_tensor)
