"""The numba rollout step: the recurrent model's step, sampling and log-probability."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from rfl.learn.agent import ModelPolicy
from rfl.learn.models import RecurrentActorCritic, VisionActorCritic, log_prob
from rfl.learn.policy_kernel import (
    ENV_SWITCH,
    MODE_MEAN,
    MODE_SAMPLE,
    MODE_ZERO,
    PolicyKernel,
    covers,
)

OBS_DIM, ACTION_DIM = 18, 14
TOLERANCE = 1e-5  # float32 rounding of torch's step against the kernel's float64


def _model(seed: int, privileged_dim: int = 0, normalize: bool = True) -> RecurrentActorCritic:
    torch.manual_seed(seed)
    model = RecurrentActorCritic(
        OBS_DIM, ACTION_DIM, privileged_dim=privileged_dim, normalize_observations=normalize
    )
    with torch.no_grad():
        for p in model.parameters():  # away from the zero actor start: every weight matters
            p.normal_(0.0, 0.3)
    model.obs_norm.update(torch.randn(100, OBS_DIM) * 2.0 + 1.0)
    return model


@pytest.mark.parametrize("mode", [MODE_MEAN, MODE_SAMPLE, MODE_ZERO])
@pytest.mark.parametrize(("privileged_dim", "normalize"), [(0, True), (6, True), (0, False)])
def test_kernel_step_is_the_torch_step_to_float32_rounding(mode, privileged_dim, normalize):
    model = _model(1, privileged_dim, normalize)
    kernel = PolicyKernel.for_model(model)
    assert kernel is not None
    state, kernel_state = model.initial_state(1), kernel.initial_state()
    generator = torch.Generator().manual_seed(2)
    moved = 0.0
    for _ in range(40):  # the LSTM state carries over the steps
        obs = (torch.randn(OBS_DIM, generator=generator) * 3.0).numpy().astype(np.float32)
        noise = torch.randn(1, ACTION_DIM, generator=generator)
        mean, log_std, value, state = model.step(torch.from_numpy(obs)[None], state)
        raw = {MODE_MEAN: mean, MODE_SAMPLE: mean + log_std.exp() * noise}.get(
            mode, torch.zeros_like(mean)
        )
        action = np.empty(ACTION_DIM, np.float32)
        log_p, kernel_value = kernel.step(obs, kernel_state, noise[0].numpy(), mode, action)
        np.testing.assert_allclose(action, raw[0].numpy(), rtol=0, atol=TOLERANCE)
        assert log_p == pytest.approx(float(log_prob(mean, log_std, raw)[0]), abs=TOLERANCE * 10)
        assert kernel_value == pytest.approx(float(value[0]), abs=TOLERANCE)
        np.testing.assert_allclose(kernel_state[0], state[0][0].numpy(), rtol=0, atol=TOLERANCE)
        np.testing.assert_allclose(kernel_state[1], state[1][0].numpy(), rtol=0, atol=TOLERANCE)
        moved = max(moved, float(np.abs(kernel_state[0]).max()))
    assert moved > 0.1  # the state really moved


def test_the_kernel_covers_the_recurrent_model_only_in_its_own_layout(monkeypatch):
    assert covers(_model(0))
    assert not covers(VisionActorCritic(12, ACTION_DIM, image_shape=(84, 84, 3)))
    relu_head = _model(0)
    relu_head.actor_head[1] = torch.nn.ReLU()
    assert not covers(relu_head)
    assert not covers(_model(0).double())
    monkeypatch.setenv(ENV_SWITCH, "0")
    assert PolicyKernel.for_model(_model(0)) is None


def test_the_policy_takes_new_weights_at_each_reset():
    model = _model(3)
    policy = ModelPolicy(model, builder=SimpleNamespace(reset=lambda env: None))
    assert policy.kernel is not None
    obs = {"observation": np.linspace(-1.0, 1.0, OBS_DIM, dtype=np.float32)}
    before, _, _ = policy.act(obs)
    model.load_state_dict(_model(4).state_dict())
    policy.reset(env=None)  # an episode start
    after, _, value = policy.act(obs)
    mean, _, ref_value, _ = model.step(
        torch.from_numpy(obs["observation"])[None], model.initial_state(1)
    )
    np.testing.assert_allclose(after, mean[0].numpy(), rtol=0, atol=TOLERANCE)
    assert value == pytest.approx(float(ref_value[0]), abs=TOLERANCE)
    assert np.abs(after - before).max() > 1e-3
