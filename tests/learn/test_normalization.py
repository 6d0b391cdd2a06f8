"""Observation and return normalisation (Kostrikov's VecNormalize): statistics, use, records."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rfl.config import compose_config
from rfl.learn.checkpoint import load_checkpoint
from rfl.learn.models import RecurrentActorCritic
from rfl.learn.normalization import (
    INITIAL_COUNT,
    NORM_EPS,
    OBS_CLIP,
    REWARD_CLIP,
    ObservationNorm,
    ReturnNorm,
    merge_moments,
)
from rfl.learn.trainer import CHECKPOINT, POLICY_FILE
from rfl.run import train


def _baselines_running_mean_std(batches: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """OpenAI baselines' RunningMeanStd, written out as there (the reference)."""
    mean, var, count = np.zeros(batches[0].shape[1:]), np.ones(batches[0].shape[1:]), 1e-4
    for x in batches:
        batch_mean, batch_var, batch_count = x.mean(axis=0), x.var(axis=0), x.shape[0]
        delta = batch_mean - mean
        tot = count + batch_count
        mean = mean + delta * batch_count / tot
        m2 = var * count + batch_var * batch_count + np.square(delta) * count * batch_count / tot
        var, count = m2 / tot, tot
    return mean, var


def test_merged_moments_equal_baselines_running_mean_std():
    rng = np.random.default_rng(0)
    batches = [rng.normal(3.0, 2.0, size=(n, 4)) for n in (5, 17, 1, 40)]
    mean, var = torch.zeros(4, dtype=torch.float64), torch.ones(4, dtype=torch.float64)
    count = torch.tensor(INITIAL_COUNT, dtype=torch.float64)
    for x in batches:
        mean, var, count = merge_moments(mean, var, count, torch.from_numpy(x))
    ref_mean, ref_var = _baselines_running_mean_std(batches)
    np.testing.assert_allclose(mean.numpy(), ref_mean, rtol=1e-12)
    np.testing.assert_allclose(var.numpy(), ref_var, rtol=1e-12)
    assert float(count) == pytest.approx(INITIAL_COUNT + 63)
    # Close to the plain moments of all samples (the initial count weighs 1e-4).
    everything = np.concatenate(batches)
    np.testing.assert_allclose(mean.numpy(), everything.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(var.numpy(), everything.var(axis=0), rtol=1e-4)


def test_observation_norm_standardises_clips_and_is_the_identity_when_off():
    norm = ObservationNorm(3)
    samples = torch.tensor([[1.0, 10.0, -2.0], [3.0, 30.0, -2.0]])
    norm.update(samples)
    out = norm(torch.tensor([[2.0, 20.0, -2.0], [1e6, 20.0, -2.0]]))
    np.testing.assert_allclose(out[0].numpy(), [0.0, 0.0, 0.0], atol=1e-2)  # initial count 1e-4
    assert out[1, 0] == OBS_CLIP  # clipped
    assert out.dtype == torch.float32
    off = ObservationNorm(3, enabled=False)
    off.update(samples)
    x = torch.randn(5, 3)
    assert off(x) is x and float(off.count) == INITIAL_COUNT


def test_return_norm_scales_by_the_running_std_of_the_discounted_return():
    norm = ReturnNorm(gamma=0.5)
    rewards = np.array([0.0, 1.0, 0.0, 2.0], dtype=np.float32)
    returns = norm.discounted_returns(rewards)
    np.testing.assert_allclose(returns, [0.0, 1.0, 0.5, 2.25])
    scaled = norm.scale_episode(rewards)
    _, ref_var = _baselines_running_mean_std([returns[:, None]])
    np.testing.assert_allclose(scaled, rewards / np.sqrt(ref_var[0] + NORM_EPS), rtol=1e-6)
    sparse = ReturnNorm(gamma=0.99).scale_episode(np.array([0.0] * 200 + [1.0], np.float32))
    assert sparse[-1] == REWARD_CLIP  # one success in 201 steps: 1 / std > 10
    off = ReturnNorm(gamma=0.99, enabled=False)
    assert off.scale_episode(rewards) is rewards


def test_normalised_rollout_steps_equal_the_learners_sequence_forward():
    torch.manual_seed(0)
    model = RecurrentActorCritic(12, 7, normalize_observations=True)
    model.actor_head[-1].weight.data.normal_()  # a non-zero actor: means depend on obs
    model.obs_norm.update(torch.randn(100, 12) * 5.0 + 2.0)
    obs = torch.randn(30, 2, 12) * 5.0 + 2.0
    stepped = []
    state = model.initial_state(2)
    for t in range(30):
        mean, _, _, state = model.step(obs[t], state)
        stepped.append(mean)
    starts = torch.zeros(30, 2, dtype=torch.bool)
    seq_mean, _, _ = model.evaluate_sequence(obs, model.initial_state(2), starts)
    torch.testing.assert_close(seq_mean, torch.stack(stepped), atol=1e-5, rtol=1e-5)
    raw = RecurrentActorCritic(12, 7)
    raw.load_state_dict(model.state_dict())  # same weights and statistics, normalisation off
    raw_mean, _, _ = raw.evaluate_sequence(obs, raw.initial_state(2), starts)
    assert not torch.allclose(raw_mean, seq_mean)


def test_defaults_normalise_observations_and_returns():
    cfg = compose_config([])
    assert cfg.algo.normalize_observations and cfg.algo.normalize_returns


@pytest.mark.slow
def test_training_updates_the_statistics_from_training_episodes_only(tmp_path):
    cfg = compose_config(["residual=hybrid", "scale=smoke"])
    train(cfg, tmp_path / "r", progress=False)
    state = load_checkpoint(tmp_path / "r" / CHECKPOINT)
    assert state is not None
    counters = state["counters"]
    # Every sample of the observation statistics is a policy step that PPO learnt from:
    # evaluation episodes (zero-shot, periodic, final) added none.
    count = float(state["model"]["obs_norm.count"])
    assert count == pytest.approx(INITIAL_COUNT + counters["learning_steps"])
    assert counters["learning_steps"] > 0
    # The return statistics saw the same training episodes (none pending at the end).
    assert not state["pending"]
    assert float(state["return_norm"]["count"]) == pytest.approx(count)
    # The final policy file holds the same statistics, weights-only.
    policy = torch.load(tmp_path / "r" / POLICY_FILE, weights_only=True)
    for key in ("obs_norm.mean", "obs_norm.var", "obs_norm.count"):
        torch.testing.assert_close(policy["model"][key], state["model"][key])
