"""Intervention states, buffer steps and the fixed evaluation policies."""

from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf

from rfl.config import compose_config
from rfl.control.fsm import State
from rfl.errors import ConfigError
from rfl.policies import make_fixed_policy
from rfl.sim import build_env
from rfl.sim.episode import run_episode


def _episode(*overrides, policy=None):
    env = build_env(compose_config(["uncertainty=none", *overrides]))
    return env, run_episode(env, 0, 0, policy=policy).row


def test_buffer_steps_add_b_physics_steps_of_controller_alone_to_move_to_preinsert():
    _, plain = _episode("residual=effort", "residual.states=[move_to_preinsert]")
    _, buffered = _episode(
        "residual=effort", "residual.states=[move_to_preinsert]", "residual.buffer_steps=100"
    )
    gained = buffered["steps_move_to_preinsert"] - plain["steps_move_to_preinsert"]
    assert gained == 100
    assert buffered["success"] == plain["success"] == 1


def test_the_policy_is_asked_only_in_its_states():
    env = build_env(compose_config(["uncertainty=none", "residual=hybrid"]))
    asked_in = []

    def policy(timestep):
        asked_in.append(env.task.fsm.state)
        return np.zeros(14)

    run_episode(env, 0, 0, policy=policy)
    assert asked_in, "the policy was never asked"
    assert set(asked_in) <= {State.SEARCH_HOLE, State.INSERTION}


def test_step_to_policy_skips_the_controller_only_states():
    env = build_env(compose_config(["uncertainty=none", "residual=hybrid"]))
    timestep, skipped = env.reset_to_policy()
    assert env.task.policy_active and skipped > 40  # move to pre-insert and find contact
    assert env.task.fsm.state in (State.SEARCH_HOLE, State.INSERTION)
    steps = 0
    while not timestep.last():
        timestep, _ = env.step_to_policy(np.zeros(14))
        steps += 1
    assert timestep.reward == 1.0 and env.task.success
    assert 1 <= steps < 20


def test_strict_preinsert_check_fails_an_effort_residual_that_pushes_the_peg_away():
    # A large constant effort in move_to_preinsert keeps the peg off its goal; the strict
    # condition ends the episode there, the lenient one moves on.
    args = ["residual=effort", "residual.states=[move_to_preinsert]"]
    push = lambda timestep: np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0])  # noqa: E731
    _, strict = _episode(*args, "fsm.strict=true", policy=push)
    _, lenient = _episode(*args, policy=push)
    assert strict["final_state"] == "recovery"
    assert strict["fsm_error"].startswith("move_to_preinsert: pose not reached")
    assert lenient["steps_find_contact"] > 0


def _policy_cfg(**values):
    return OmegaConf.create({"name": "constant", "value": 0.0, "path": None, **values})


def test_constant_policy_takes_a_scalar_or_a_list():
    assert np.all(make_fixed_policy(_policy_cfg(value=0.25), 7, 0)(None) == 0.25)
    value = [0.1 * i for i in range(6)]
    np.testing.assert_array_equal(make_fixed_policy(_policy_cfg(value=value), 6, 0)(None), value)


@pytest.mark.parametrize("value", [[0.1, 0.2], 1.5, "x"])
def test_bad_constant_policy_values_name_the_key(value):
    with pytest.raises(ConfigError, match=r"policy\.value"):
        make_fixed_policy(_policy_cfg(value=value), 7, 0)


def test_random_policy_is_seeded_and_bounded():
    cfg = OmegaConf.create({"name": "random", "value": 0.0, "path": None})
    a = [make_fixed_policy(cfg, 14, seed=3)(None) for _ in range(1)]
    b = [make_fixed_policy(cfg, 14, seed=3)(None) for _ in range(1)]
    np.testing.assert_array_equal(a, b)
    samples = np.array([make_fixed_policy(cfg, 14, seed=s)(None) for s in range(20)])
    assert np.all(np.abs(samples) <= 1.0) and samples.std() > 0.3


@pytest.mark.parametrize(
    "override",
    [
        f"residual={m}"
        for m in (
            "none",
            "effort",
            "wrench",
            "joint_feedback",
            "pose_feedback",
            "hybrid",
            "scratch",
        )
    ]
    + ["controller=impedance", "controller=adaptive", "curriculum=adaptive", "curriculum=fixed"],
)
def test_every_config_option_composes_and_builds(override):
    env = build_env(compose_config([override, "uncertainty=none"]))
    env.reset()


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("residual.states=[hover]", "residual.states"),
        ("residual.buffer_steps=-1", "residual.buffer_steps"),
        ("residual.scale=[1.0]", "residual.scale"),
        ("residual.name=teleport", "residual.name"),
        ("controller.stiffness=[1,2,3]", "controller.stiffness"),
        ("fsm.timeouts_s.insertion=0", "fsm.timeouts_s.insertion"),
    ],
)
def test_bad_residual_and_controller_values_name_the_key(override, key):
    with pytest.raises(ConfigError) as info:
        compose_config([override])
    assert info.value.key == key
