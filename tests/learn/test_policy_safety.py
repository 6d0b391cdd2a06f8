"""Random network weights stay safe; a trained checkpoint can be evaluated."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rfl.config import compose_config
from rfl.learn.observations import PRIVILEGED_DIM, STATE_DIM
from rfl.learn.rollout import EpisodeJob, EpisodeRunner
from rfl.residual.base import ResidualCommand
from rfl.sim.loop import STAT_MAX_ABS_TORQUE_NM, STAT_MAX_TORQUE_RATE_NM_S
from rfl.sim.panda import TORQUE_LIMITS_NM


@pytest.mark.parametrize("mode", ["hybrid", "wrench", "scratch"])
def test_random_weights_keep_torques_within_limits_and_residuals_within_scale(mode):
    cfg = compose_config([f"residual={mode}", "uncertainty=both", "seed=4"])
    runner = EpisodeRunner(cfg)
    generator = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in runner.model.parameters():
            p.copy_(torch.randn(p.shape, generator=generator) * 3.0)  # wild weights
    task = runner.env.task
    split = task.residual.split
    seen: list[np.ndarray] = []

    def recording_split(action, command: ResidualCommand) -> None:
        split(action, command)
        seen.append(np.concatenate([command.d_tau, command.d_q, command.d_pose, command.d_wrench]))

    task.residual.split = recording_split
    result = runner.run(EpisodeJob("train", 0, 0, 0.015, 0.1))
    assert result.policy_steps > 0 and seen
    assert np.all(np.abs(result.actions) > 0)  # the policy really acted
    assert np.max(np.abs(np.array(seen))) <= task.residual.scale.max() + 1e-12
    assert task.stats[STAT_MAX_ABS_TORQUE_NM] <= TORQUE_LIMITS_NM.max() + 1e-9
    assert task.stats[STAT_MAX_TORQUE_RATE_NM_S] <= 1000.0 + 1e-6
    assert runner.env.physics.data.warning.number.sum() == 0 or task.fault


@pytest.mark.slow
@pytest.mark.parametrize("privileged", [False, True])
def test_evaluate_a_trained_checkpoint(tmp_path, privileged):
    """Train at smoke scale, evaluate the checkpoint; with a privileged critic, the wider
    observation goes through rollouts, the learner, the checkpoint and its evaluation."""
    from rfl.errors import ConfigError
    from rfl.evaluate import evaluate
    from rfl.run import train

    run = tmp_path / "run"
    train_cfg = compose_config(
        ["residual=hybrid", "uncertainty=none", f"model.privileged_critic={privileged}"]
    )
    train(train_cfg, run, progress=False)
    cfg = compose_config(
        [
            "residual=hybrid",
            "policy=checkpoint",
            f"policy.path={run}",
            "uncertainty=none",
            "episodes=2",
        ],
        config_name="evaluate",
    )
    summary = evaluate(cfg, tmp_path / "eval")
    assert summary["episodes"] == 2 and summary["success_rate"] == 1.0
    if privileged:
        model = torch.load(run / "checkpoint.pt", weights_only=True)["model"]
        assert model["encoder.0.weight"].shape[1] == STATE_DIM  # the actor's trunk: 12 inputs
        assert model["critic_head.0.weight"].shape[1] == 64 + PRIVILEGED_DIM
    wrong = compose_config(
        ["residual=effort", "policy=checkpoint", f"policy.path={run}"], config_name="evaluate"
    )
    with pytest.raises(ConfigError, match="residual"):
        evaluate(wrong, tmp_path / "wrong")
    rescaled = compose_config(
        [
            "residual=hybrid",
            f"residual.scale=[{','.join(['0.1'] * 14)}]",  # within bounds, not the trained scale
            "policy=checkpoint",
            f"policy.path={run}",
        ],
        config_name="evaluate",
    )
    with pytest.raises(ConfigError, match=r"residual\.scale"):
        evaluate(rescaled, tmp_path / "rescaled")
    missing = compose_config(["residual=hybrid", "policy=checkpoint"], config_name="evaluate")
    with pytest.raises(ConfigError, match=r"policy\.path"):
        evaluate(missing, tmp_path / "missing")
