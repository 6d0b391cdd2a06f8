"""The one episode loop (rfl.sim.episode.run_episode) of training, rfl.evaluate and
policy=checkpoint: policy steps, episode ends, the cached and the observed path, faults."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rfl.config import compose_config
from rfl.learn.checkpoint import save_checkpoint
from rfl.learn.rollout import EVAL, TRAIN, EpisodeJob, EpisodeRunner, episode_seeds
from rfl.policies import CheckpointPolicy
from rfl.sim import build_env
from rfl.sim.episode import run_episode


def _env(*overrides: str):
    return build_env(compose_config(list(overrides)))


def test_zero_action_at_no_uncertainty_succeeds_in_a_few_policy_steps():
    result = run_episode(_env("uncertainty=none", "residual=hybrid"), 0, 0)
    assert 3 <= result.policy_steps <= 12  # ~6: the policy acts in search_hole and insertion
    assert result.rewards[-1] == 1.0 and result.rewards[:-1].sum() == 0.0
    assert result.terminated and result.row["success"] == 1 and result.row["fault"] == ""


def test_the_time_limit_truncates():
    result = run_episode(
        _env("uncertainty=none", "residual=hybrid", "world.time_limit_s=3.0"), 0, 0
    )
    assert not result.terminated and result.row["success"] == 0
    assert result.policy_steps > 0 and result.rewards.sum() == 0.0 and result.row["fault"] == ""


def test_without_a_residual_the_policy_is_never_asked():
    def policy(timestep):
        raise AssertionError("asked")

    result = run_episode(_env("uncertainty=none", "residual=none"), 0, 0, policy=policy)
    assert result.policy_steps == 0 and result.terminated and result.row["success"] == 1


def test_a_traced_episode_sees_every_control_step_of_the_same_episode():
    """The observed path (trace, frames) simulates every control step; the plain path
    restores the cached prefix: the same episodes, bit for bit, the first (which records the
    prefix) and the next (which restores it)."""
    overrides = ("uncertainty=both", "residual=hybrid", "seed=3")
    plain, observed = _env(*overrides), _env(*overrides)

    def policy(timestep):
        return np.full(14, 0.05)

    frames, steps = [], []
    step = observed.step
    observed.step = lambda action: steps.append(1) or step(action)  # count the control steps
    for episode in range(2):
        frames.clear(), steps.clear()
        a = run_episode(plain, episode, 3, policy=policy)
        b = run_episode(
            observed,
            episode,
            3,
            policy=policy,
            trace=True,
            on_control_step=lambda: frames.append(1),
        )
        a.row.pop("wall_s"), b.row.pop("wall_s")
        assert a.row == b.row and a.terminated == b.terminated
        np.testing.assert_array_equal(a.rewards, b.rewards)
        assert a.policy_steps > 0 and len(b.trace) == b.row["physics_steps"]
        assert len(frames) == 1 + len(steps)  # after the reset and every control step
        assert len(steps) >= b.row["physics_steps"] / 25
    assert plain.task.prefix_cache.restored == 1 and observed.task.prefix_cache.restored == 0


def _random_weights(runner: EpisodeRunner) -> dict:
    torch.manual_seed(5)
    with torch.no_grad():
        torch.nn.init.normal_(runner.model.actor_head[2].weight, std=0.3)
    return {k: v.clone() for k, v in runner.model.state_dict().items()}


def test_training_evaluation_and_policy_checkpoint_run_the_same_episode(tmp_path):
    cfg = compose_config(["uncertainty=both", "residual=hybrid", "seed=2"])
    runner = EpisodeRunner(cfg)
    weights = _random_weights(runner)
    job = EpisodeJob(EVAL, 1000, 0, 0.01, 0.05)
    data = runner.run(job)
    save_checkpoint({"config_hash": "x", "model": weights}, tmp_path / "policy.pt")
    env = build_env(cfg)
    env.random_state.seed(episode_seeds(2, job.env_id, job.episode)[0])
    env.task.set_uncertainty(job.pos_std_m, job.ori_std_rad)
    result = run_episode(env, 0, 2, policy=CheckpointPolicy(cfg, str(tmp_path), env))
    assert data.policy_steps == result.policy_steps > 0
    assert data.physics_steps == result.row["physics_steps"]
    assert data.success == bool(result.row["success"])
    np.testing.assert_array_equal(data.rewards, result.rewards.astype(np.float32))
    # The evaluation job's raw actions are the policy's means: they moved the arm.
    assert np.abs(data.actions).max() > 0.01


@pytest.mark.parametrize("kind", ["nan_action", "divergence"])
def test_an_injected_fault_ends_its_training_episode_as_a_failure(kind):
    runner = EpisodeRunner(compose_config(["uncertainty=both", "residual=hybrid", "seed=1"]))
    data = runner.run(EpisodeJob(TRAIN, 0, 0, 0.01, 0.05, inject=kind))
    assert data.fault in ("non-finite action", "mujoco warning", "non-finite state")
    assert data.terminated and not data.success and data.policy_steps == 3
    assert data.rewards.sum() == 0.0 and data.final_value == 0.0
    again = runner.run(EpisodeJob(TRAIN, 0, 1, 0.01, 0.05))  # the next episode is fine
    assert again.fault == "" and again.policy_steps > 3
