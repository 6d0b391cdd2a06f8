"""Actor-critic models: initialisation, sequence evaluation == stepping, actions, CNN shapes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from rfl.errors import ConfigError
from rfl.learn.actor_critic import plain_forward
from rfl.learn.models import (
    DEFAULT_INIT_LOG_STD,
    PIXELS_KEY,
    STATE_KEY,
    HeldNoise,
    RecurrentActorCritic,
    VisionActorCritic,
    entropy,
    log_prob,
    sample_action,
)
from rfl.residual import make_residual

OBS_DIM = 12  # tcp position 3 + Euler angles 3 + wrench 6 (§V-C)
ACTION_DIM = 6


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _model(seed: int = 0, **kw) -> RecurrentActorCritic:
    torch.manual_seed(seed)
    return RecurrentActorCritic(OBS_DIM, ACTION_DIM, **kw)


def _images(shape: tuple[int, ...], seed: int) -> torch.Tensor:
    return torch.randint(0, 256, shape, generator=_gen(seed), dtype=torch.uint8)


def test_initial_mean_action_is_exactly_zero() -> None:
    model = _model()
    obs = 100.0 * torch.randn(5, OBS_DIM, generator=_gen(1))
    mean, log_std, value, (h, c) = model.step(obs, model.initial_state(5))
    assert torch.equal(mean, torch.zeros(5, ACTION_DIM))
    assert torch.equal(log_std, torch.full((5, ACTION_DIM), DEFAULT_INIT_LOG_STD))
    assert value.shape == (5,) and torch.all(value != 0)  # the critic is not zero
    assert h.shape == c.shape == (5, 64)

    seq = 10.0 * torch.randn(4, 3, OBS_DIM, generator=_gen(2))
    mean_seq, _, _ = model.evaluate_sequence(
        seq, model.initial_state(3), torch.zeros(4, 3, dtype=torch.bool)
    )
    assert torch.equal(mean_seq, torch.zeros(4, 3, ACTION_DIM))


def _assert_rows_orthonormal(w: torch.Tensor, gain: float) -> None:
    """(Semi-)orthogonal with ``gain``: the smaller Gram matrix is gain^2 I."""
    w = w.reshape(w.shape[0], -1)
    gram = w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w
    eye = torch.eye(gram.shape[0])
    torch.testing.assert_close(gram, gain**2 * eye, atol=1e-5, rtol=0)


def test_orthogonal_initialisation() -> None:
    model = _model()
    g = math.sqrt(2.0)
    _assert_rows_orthonormal(model.encoder[0].weight, g)  # 64 x 12: columns
    _assert_rows_orthonormal(model.actor_head[0].weight, g)  # square 64 x 64
    _assert_rows_orthonormal(model.critic_head[0].weight, g)
    for name in ("weight_ih_l0", "weight_hh_l0"):  # per gate block, each 64 x 64
        for block in getattr(model.lstm, name).detach().chunk(4, dim=0):
            _assert_rows_orthonormal(block, g)
    _assert_rows_orthonormal(model.critic_head[2].weight, 1.0)  # 1 x 64, gain 1
    assert torch.count_nonzero(model.actor_head[2].weight) == 0
    assert torch.count_nonzero(model.actor_head[2].bias) == 0
    for name, p in model.named_parameters():
        if "bias" in name:
            assert torch.count_nonzero(p) == 0, name

    vision = VisionActorCritic(state_dim=OBS_DIM, action_dim=ACTION_DIM)
    for layer in (vision.cnn[0], vision.cnn[2], vision.cnn[4]):  # out < in * k * k
        _assert_rows_orthonormal(layer.weight.detach(), g)
    _assert_rows_orthonormal(vision.critic_head[2].weight, 1.0)
    assert torch.count_nonzero(vision.actor_head[2].weight) == 0


def _random_heads(model: torch.nn.Module, seed: int) -> None:
    """Give the zero-initialised actor output layer random weights (a trained-ish policy)."""
    torch.manual_seed(seed)
    with torch.no_grad():
        torch.nn.init.normal_(model.actor_head[2].weight, std=0.1)
        torch.nn.init.normal_(model.actor_head[2].bias, std=1.0)


def _step_through(model, obs, state, starts):
    means, values = [], []
    for t in range(obs.shape[0]):
        mean, _, value, state = model.step(obs[t], state, starts[t])
        means.append(mean)
        values.append(value)
    return torch.stack(means), torch.stack(values), state


@pytest.mark.parametrize("with_resets", [True, False])
def test_evaluate_sequence_equals_stepping(with_resets: bool) -> None:
    model = _model(3)
    _random_heads(model, 4)
    T, B = 30, 3
    obs = torch.randn(T, B, OBS_DIM, generator=_gen(5))
    state = tuple(torch.randn(B, 64, generator=_gen(6 + i)) for i in range(2))
    starts = torch.zeros(T, B, dtype=torch.bool)
    if with_resets:
        starts[0, 1] = True  # a reset on the very first step (the stored state is dropped)
        starts[3, 0] = True  # resets in the middle
        starts[6, 2] = True
        starts[7, 0] = True
        starts[20, 1] = True
    ref_mean, ref_value, _ = _step_through(model, obs, state, starts)
    mean, log_std, values = model.evaluate_sequence(obs, state, starts)
    assert mean.shape == (T, B, ACTION_DIM) and log_std.shape == (T, B, ACTION_DIM)
    assert values.shape == (T, B)
    torch.testing.assert_close(mean.detach(), ref_mean, atol=1e-6, rtol=0)
    torch.testing.assert_close(values.detach(), ref_value, atol=1e-6, rtol=0)

    # The reset really matters: the column without a reset at t=3 would differ, and the steps
    # before it would not (up to rounding: BLAS may block a longer segment's products otherwise).
    if with_resets:
        no_reset = starts.clone()
        no_reset[3, 0] = False
        other, _, _ = model.evaluate_sequence(obs, state, no_reset)
        assert not torch.allclose(other[3:, 0], mean[3:, 0])
        torch.testing.assert_close(other[:3], mean[:3], atol=1e-6, rtol=0)

    # Autograd flows through the sequence (the learner's path).
    values.sum().backward()
    assert model.lstm.weight_hh_l0.grad is not None
    assert torch.count_nonzero(model.lstm.weight_hh_l0.grad) > 0


@pytest.mark.parametrize("activation", [torch.nn.Tanh, torch.nn.ReLU])
def test_plain_forward_is_the_module_call_bit_for_bit(activation) -> None:
    torch.manual_seed(2)
    layers = torch.nn.Sequential(
        torch.nn.Linear(OBS_DIM, 64), activation(), torch.nn.Linear(64, ACTION_DIM)
    )
    x = torch.randn(5, OBS_DIM, generator=_gen(3))
    assert torch.equal(plain_forward(layers, x), layers(x))
    assert torch.equal(plain_forward(layers[0], x), layers[0](x))
    other = torch.nn.Identity()  # a layer type without a functional op: called as usual
    assert plain_forward(other, x) is x


def test_step_is_the_module_forward_bit_for_bit() -> None:
    """``step`` (functional layers, inference mode) computes what the modules compute."""
    model = _model(3, normalize_observations=True)
    _random_heads(model, 4)
    model.obs_norm.update(torch.randn(50, OBS_DIM, generator=_gen(7)) * 3.0)
    obs = torch.randn(1, OBS_DIM, generator=_gen(5))
    state = tuple(torch.randn(1, 64, generator=_gen(6 + i)) for i in range(2))
    mean, log_std, value, (h, c) = model.step(obs, state)
    with torch.no_grad():
        x = model.encoder(model.obs_norm(obs))
        h_ref, c_ref = torch.lstm_cell(x, state, *model.lstm.all_weights[0])
        assert torch.equal(h, h_ref) and torch.equal(c, c_ref)
        assert torch.equal(mean, model.actor_head(h_ref))
        assert torch.equal(value, model.critic_head(h_ref).squeeze(-1))
        assert torch.equal(log_std, model.actor_log_std.expand_as(mean))
    assert torch.is_inference(mean) and not mean.requires_grad


def test_step_resets_state_where_an_episode_starts() -> None:
    model = _model(7)
    obs = torch.randn(2, OBS_DIM, generator=_gen(8))
    state = tuple(torch.randn(2, 64, generator=_gen(9 + i)) for i in range(2))
    start = torch.tensor([True, False])
    _, _, v_reset, _ = model.step(obs, state, start)
    _, _, v_fresh, _ = model.step(obs, model.initial_state(2))
    _, _, v_kept, _ = model.step(obs, state)
    assert v_reset[0] == v_fresh[0]
    assert v_reset[1] == v_kept[1]
    assert v_reset[0] != v_kept[0]


def test_actions_within_bounds_after_env_clip_and_log_probs_finite() -> None:
    model = _model(10)
    _random_heads(model, 11)
    obs = 1e4 * torch.randn(64, OBS_DIM, generator=_gen(12))  # wrench spikes, unnormalised
    mean, log_std, _, _ = model.step(obs, model.initial_state(64))
    action = sample_action(mean, log_std, _gen(13))
    lp = log_prob(mean, log_std, action)
    assert lp.shape == (64,) and torch.isfinite(lp).all()
    assert (action.abs() > 1).any()  # unbounded Gaussian: the env must clip
    mode = make_residual("wrench", [1.0] * ACTION_DIM)
    for a in action.numpy():
        clipped = mode.scaled(a)
        assert np.all(np.abs(clipped) <= 1.0)


def test_sample_and_log_prob() -> None:
    mean = torch.tensor([[0.3, -0.2], [0.0, 1.0]])
    log_std = torch.tensor([-1.0, 0.5]).expand_as(mean)
    a1 = sample_action(mean, log_std, _gen(0))
    a2 = sample_action(mean, log_std, _gen(0))
    assert torch.equal(a1, a2)  # explicit generator, no global RNG
    torch.manual_seed(123)
    a3 = sample_action(mean, log_std, _gen(0))
    assert torch.equal(a1, a3)
    ref = torch.distributions.Normal(mean, log_std.exp())
    torch.testing.assert_close(log_prob(mean, log_std, a1), ref.log_prob(a1).sum(-1))
    torch.testing.assert_close(entropy(log_std), ref.entropy().sum(-1))
    # Sample statistics: mean and std per dimension.
    big = sample_action(torch.zeros(20000, 2), torch.tensor([-1.0, 0.5]), _gen(1))
    torch.testing.assert_close(big.mean(0), torch.zeros(2), atol=0.05, rtol=0)
    torch.testing.assert_close(big.std(0), torch.tensor([-1.0, 0.5]).exp(), atol=0.05, rtol=0)


def test_held_noise_of_one_step_draws_as_sample_action_does() -> None:
    means = [torch.full((1, 3), 0.1 * t) for t in range(5)]
    log_std = torch.tensor([-1.6, -1.0, 0.0])
    reference_gen, held = _gen(4), HeldNoise(1, _gen(4))
    for mean in means:
        assert torch.equal(held.sample(mean, log_std), sample_action(mean, log_std, reference_gen))


def test_held_noise_keeps_its_draw_for_hold_steps_then_draws_anew() -> None:
    log_std = torch.tensor([-1.0, 0.5])
    held = HeldNoise(3, _gen(5))
    means = [torch.full((1, 2), 0.2 * t) for t in range(7)]
    offsets = [held.sample(mean, log_std) - mean for mean in means]
    for block in (offsets[0:3], offsets[3:6]):
        assert all(torch.allclose(o, block[0]) for o in block)
    assert not torch.allclose(offsets[0], offsets[3])
    assert not torch.allclose(offsets[3], offsets[6])
    # Each draw is the same N(0, std^2) as a step's: the statistics of many held draws.
    big = HeldNoise(2, _gen(6))
    draws = torch.cat([big.sample(torch.zeros(1000, 2), log_std) for _ in range(20)][::2])
    torch.testing.assert_close(draws.std(0), log_std.exp(), atol=0.05, rtol=0)
    with pytest.raises(ConfigError, match=r"model\.noise_hold_steps"):
        HeldNoise(0, _gen(0))


def test_vision_model_shapes_and_sequences() -> None:
    torch.manual_seed(0)
    model = VisionActorCritic(state_dim=OBS_DIM, action_dim=ACTION_DIM)
    assert model.cnn_out == 32 * 7 * 7  # 84 -> 20 -> 9 -> 7
    B = 2
    obs = {PIXELS_KEY: _images((B, 84, 84, 3), 1), STATE_KEY: torch.randn(B, OBS_DIM)}
    mean, log_std, value, state = model.step(obs, model.initial_state(B))
    assert mean.shape == log_std.shape == (B, ACTION_DIM)
    assert value.shape == (B,) and state == ()
    assert torch.equal(mean, torch.zeros(B, ACTION_DIM))

    _random_heads(model, 1)
    T = 3
    seq = {PIXELS_KEY: _images((T, B, 84, 84, 3), 2), STATE_KEY: torch.randn(T, B, OBS_DIM)}
    mean, log_std, values = model.evaluate_sequence(seq, (), torch.zeros(T, B, dtype=torch.bool))
    assert mean.shape == log_std.shape == (T, B, ACTION_DIM) and values.shape == (T, B)
    for t in range(T):  # a few float32 ulps: the convolutions pick kernels by batch size
        m_t, _, v_t, _ = model.step({k: v[t] for k, v in seq.items()}, ())
        torch.testing.assert_close(mean[t].detach(), m_t, atol=1e-6, rtol=1e-6)
        torch.testing.assert_close(values[t].detach(), v_t, atol=1e-6, rtol=1e-6)
    with pytest.raises(ValueError, match="pixels"):
        model.step({PIXELS_KEY: _images((B, 64, 64, 3), 3), STATE_KEY: torch.randn(B, 12)}, ())


def test_constructors_validate_arguments() -> None:
    with pytest.raises(ConfigError, match=r"model\.obs_dim"):
        RecurrentActorCritic(0, ACTION_DIM)
    with pytest.raises(ConfigError, match=r"model\.init_log_std"):
        RecurrentActorCritic(OBS_DIM, ACTION_DIM, init_log_std=float("nan"))
    with pytest.raises(ConfigError, match=r"model\.image_shape"):
        VisionActorCritic(OBS_DIM, ACTION_DIM, image_shape=(84, 84))
    with pytest.raises(ConfigError, match=r"model\.image_shape"):
        VisionActorCritic(OBS_DIM, ACTION_DIM, image_shape=(16, 16, 3))


PRIVILEGED = 6


def test_privileged_entries_reach_the_critic_and_never_the_actor() -> None:
    torch.manual_seed(20)
    model = RecurrentActorCritic(OBS_DIM + PRIVILEGED, ACTION_DIM, privileged_dim=PRIVILEGED)
    _random_heads(model, 21)
    T, B = 12, 2
    obs = torch.randn(T, B, OBS_DIM + PRIVILEGED, generator=_gen(22))
    other = obs.clone()
    other[..., OBS_DIM:] = torch.randn(T, B, PRIVILEGED, generator=_gen(23))
    starts = torch.zeros(T, B, dtype=torch.bool)
    starts[5, 1] = True
    state = model.initial_state(B)
    mean, _, values = model.evaluate_sequence(obs, state, starts)
    mean_other, _, values_other = model.evaluate_sequence(other, state, starts)
    assert torch.equal(mean, mean_other)  # the actor (and the LSTM) never read them
    assert not torch.allclose(values, values_other)  # the critic does
    ref_mean, ref_value, _ = _step_through(model, obs, state, starts)
    torch.testing.assert_close(mean.detach(), ref_mean, atol=1e-6, rtol=0)
    torch.testing.assert_close(values.detach(), ref_value, atol=1e-6, rtol=0)
    assert model.encoder[0].in_features == OBS_DIM

    torch.manual_seed(24)
    vision = VisionActorCritic(
        OBS_DIM + PRIVILEGED, ACTION_DIM, image_shape=(36, 36, 3), privileged_dim=PRIVILEGED
    )
    _random_heads(vision, 25)
    pixels = _images((B, 36, 36, 3), 26)
    state_obs = torch.randn(B, OBS_DIM + PRIVILEGED, generator=_gen(27))
    state_other = state_obs.clone()
    state_other[:, OBS_DIM:] += 1.0
    m1, _, v1, _ = vision.step({PIXELS_KEY: pixels, STATE_KEY: state_obs})
    m2, _, v2, _ = vision.step({PIXELS_KEY: pixels, STATE_KEY: state_other})
    assert torch.equal(m1, m2) and not torch.allclose(v1, v2)


def test_privileged_entries_must_leave_the_policy_some_inputs() -> None:
    with pytest.raises(ConfigError, match=r"model\.privileged_critic"):
        RecurrentActorCritic(PRIVILEGED, ACTION_DIM, privileged_dim=PRIVILEGED)
    with pytest.raises(ConfigError, match=r"model\.privileged_critic"):
        VisionActorCritic(OBS_DIM, ACTION_DIM, privileged_dim=-1)


def test_a_training_episode_holds_its_exploration_noise_for_noise_hold_steps():
    """A fresh model's mean action is 0 (zero-initialised last layer), so a training
    episode's raw actions are its noise: constant over blocks of ``noise_hold_steps``."""
    from rfl.config import compose_config
    from rfl.learn.rollout import EpisodeJob, EpisodeRunner

    cfg = compose_config(["residual=hybrid", "uncertainty=both", "model.noise_hold_steps=4"])
    result = EpisodeRunner(cfg).run(EpisodeJob("train", 0, 0, 0.015, 0.1))
    actions = result.actions
    assert result.policy_steps >= 8 and np.all(np.abs(actions) > 0)
    for start in range(0, len(actions), 4):
        block = actions[start : start + 4]
        assert np.array_equal(block, np.broadcast_to(block[0], block.shape))
    assert not np.array_equal(actions[0], actions[4])
