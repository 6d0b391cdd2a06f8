"""The TorchRL adapter: specs, episode ends, seeding, faults, the curriculum hook."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import check_env_specs

from rfl.config import compose_config
from rfl.control.fsm import State
from rfl.learn.env import InsertionEnv

MODES = ("effort", "wrench", "joint_feedback", "pose_feedback", "hybrid", "scratch")


def make_env(*overrides: str, observation: str = "proprio", **kwargs) -> InsertionEnv:
    return InsertionEnv(compose_config(list(overrides)), observation=observation, **kwargs)


def random_policy(dim: int, seed: int):
    generator = torch.Generator().manual_seed(seed)

    def policy(td: TensorDictBase) -> TensorDictBase:
        return td.set("action", torch.rand(dim, generator=generator) * 2 - 1)

    return policy


def zero_rollout(env: InsertionEnv, max_steps: int = 1000) -> TensorDictBase:
    dim = env.action_spec.shape[0]
    return env.rollout(max_steps, lambda td: td.set("action", torch.zeros(dim)))


@pytest.fixture(scope="module")
def nominal_env():
    """residual=hybrid with the hole at its nominal pose."""
    env = make_env("uncertainty=none", "residual=hybrid")
    yield env
    env.close()


@pytest.mark.parametrize("mode", MODES)
def test_check_env_specs_proprio(mode):
    env = make_env("uncertainty=none", f"residual={mode}")
    dim = env.action_spec.shape[0]
    assert dim == len(env.cfg.residual.scale) > 0
    assert env.action_spec.dtype == torch.float32
    assert torch.all(env.action_spec.space.low == -1) and torch.all(env.action_spec.space.high == 1)
    check_env_specs(env, seed=0)
    td = env.rollout(5)
    assert td["next", "observation"].shape == (td.shape[0], 12)
    env.close()


def test_check_env_specs_with_the_privileged_critic_entries():
    env = make_env("uncertainty=both", "residual=joint_feedback", "model.privileged_critic=true")
    check_env_specs(env, seed=0)
    td = env.rollout(5)
    assert td["next", "observation"].shape == (td.shape[0], 18)
    env.close()


def test_check_env_specs_no_residual_has_an_empty_action():
    env = make_env("uncertainty=none", "residual=none")
    assert env.action_spec.shape == (0,)
    check_env_specs(env, seed=0)
    env.close()


@pytest.mark.slow
def test_check_env_specs_vision_hybrid():
    env = make_env("uncertainty=none", "residual=hybrid", observation="vision")
    assert env.observation_spec["pixels"].shape == (84, 84, 3)
    assert env.observation_spec["pixels"].dtype == torch.uint8
    check_env_specs(env, seed=0)
    td = env.rollout(5)
    pixels = td["next", "pixels"]
    assert pixels.dtype == torch.uint8 and pixels.shape == (td.shape[0], 84, 84, 3)
    assert pixels.float().std() > 10
    env.close()


def test_zero_action_at_no_uncertainty_succeeds_in_a_few_policy_steps(nominal_env):
    td = zero_rollout(nominal_env)
    n = td.shape[0]
    assert 3 <= n <= 12  # ~6: the policy acts in search_hole and insertion only
    reward = td["next", "reward"].squeeze(-1)
    assert reward[-1] == 1.0 and reward[:-1].sum() == 0.0
    assert td["next", "success"][-1].item() and not td["next", "success"][:-1].any()
    assert td["next", "terminated"][-1].item() and not td["next", "truncated"].any()
    assert not td["next", "done"][:-1].any() and not td["next", "fault"].any()
    assert td["next", "fsm_state"][-1].item() == State.INSERTION
    # The reset ran the controller alone to the policy's first state (~110 control steps).
    skipped = td["control_steps"][0].item()
    assert 80 < skipped < 200 and td["fsm_state"][0].item() in (State.SEARCH_HOLE, State.INSERTION)
    assert torch.all(td["next", "control_steps"] >= 1)


def test_zero_action_with_both_uncertainties_takes_many_policy_steps():
    env = make_env("uncertainty=both", "residual=hybrid", "seed=3")
    td = zero_rollout(env)
    assert 50 <= td.shape[0] <= 400
    assert td["next", "done"][-1].item() and not td["next", "done"][:-1].any()
    last = td[-1]["next"]
    assert last["terminated"].item() != last["truncated"].item()
    assert last["reward"].item() == float(last["success"].item())
    env.close()


def test_time_limit_truncates():
    env = make_env("uncertainty=none", "residual=hybrid", "world.time_limit_s=3.0")
    td = zero_rollout(env)
    last = td[-1]["next"]
    assert last["truncated"].item() and last["done"].item()
    assert not last["terminated"].item() and not last["success"].item()
    assert not last["fault"].item() and last["reward"].item() == 0.0
    env.close()


def test_no_residual_episode_is_one_step_of_the_plain_controller():
    env = make_env("uncertainty=none", "residual=none")
    td = env.rollout(10)
    assert td.shape == (1,)
    assert td["next", "success"].item() and td["next", "reward"].item() == 1.0
    assert td["next", "terminated"].item()
    assert td["control_steps"].item() > 100 and td["next", "control_steps"].item() == 0
    td = env.rollout(10)  # and again
    assert td.shape == (1,) and td["next", "success"].item()
    env.close()


def test_same_seed_gives_the_same_episodes_and_another_seed_differs():
    cfg = compose_config(["uncertainty=both", "residual=hybrid"])
    envs = [InsertionEnv(cfg) for _ in range(3)]
    observations = []
    for env, seed in zip(envs, (11, 11, 12), strict=True):
        env.set_seed(seed)
        td = env.rollout(25, random_policy(14, seed=0), break_when_any_done=False)
        observations.append(torch.cat([td["observation"][:1], td["next", "observation"]]))
    torch.testing.assert_close(observations[0], observations[1], rtol=0, atol=0)
    assert observations[0].shape != observations[2].shape or not torch.equal(
        observations[0], observations[2]
    )
    # Reseeding rewinds the episode sequence of a used environment.
    envs[0].set_seed(11)
    td = envs[0].rollout(25, random_policy(14, seed=0), break_when_any_done=False)
    again = torch.cat([td["observation"][:1], td["next", "observation"]])
    torch.testing.assert_close(again, observations[0], rtol=0, atol=0)
    for env in envs:
        env.close()


@pytest.mark.parametrize("policy_steps_before", [0, 2])
def test_nan_action_is_a_fault_and_the_next_reset_works(nominal_env, policy_steps_before):
    """Also at the first policy step, whose action the state machine drops (its tick there
    leaves search_hole for force_alignment): a NaN policy is a failure wherever it shows."""
    env = nominal_env
    td = env.reset()
    for _ in range(policy_steps_before):
        td = env.step(td.set("action", torch.zeros(14)))["next"].clone()
        assert not td["done"].item()
    td["action"] = torch.full((14,), float("nan"))
    out = env.step(td)["next"]
    assert out["terminated"].item() and out["done"].item() and not out["truncated"].item()
    assert out["fault"].item() and not out["success"].item()
    assert out["reward"].item() == 0.0 and out["control_steps"].item() == 0
    assert torch.all(torch.isfinite(out["observation"]))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(out.clone().set("action", torch.zeros(14)))
    td = zero_rollout(env)
    assert td["next", "success"][-1].item() and not td["next", "fault"].any()


def test_physics_divergence_is_a_fault_and_the_next_reset_works(nominal_env):
    env = nominal_env
    td = env.reset()
    env.composer_env.physics.data.qvel[:] = 1e10
    out = env.step(td.set("action", torch.zeros(14)))["next"]
    assert out["terminated"].item() and out["fault"].item() and not out["success"].item()
    assert out["reward"].item() == 0.0
    assert torch.all(torch.isfinite(out["observation"]))
    assert env.task.fault == "mujoco warning"
    td = zero_rollout(env)
    assert td["next", "success"][-1].item()


def test_step_after_the_end_needs_a_reset(nominal_env):
    env = nominal_env
    td = zero_rollout(env)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(td[-1]["next"].clone().set("action", torch.zeros(14)))


def test_set_uncertainty_is_used_from_the_next_reset():
    env = make_env("uncertainty=none", "residual=hybrid", pos_std_m=0.0, ori_std_rad=0.0)
    assert env.uncertainty == (0.0, 0.0)
    env.reset()
    np.testing.assert_allclose(env.task.hole_pose.pos_m, [0.5, 0.0, 0.10])
    env.set_uncertainty(0.01, 0.05)
    assert env.uncertainty == (0.01, 0.05) == env.task.uncertainty
    env.reset()
    assert not np.allclose(env.task.hole_pose.pos_m, [0.5, 0.0, 0.10])
    with pytest.raises(ValueError, match="pos_std_m"):
        env.set_uncertainty(-1.0, 0.0)
    env.close()


def test_constructor_stds_override_the_config():
    env = make_env("uncertainty=none", "residual=hybrid", pos_std_m=0.004, ori_std_rad=0.02)
    assert env.uncertainty == (0.004, 0.02)
    env.close()
