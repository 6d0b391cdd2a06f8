"""The cached free-space prefix (``rfl.sim.prefix``) gives the simulated episodes bit for bit.

Each comparison runs the same episodes (same seeds, hole-pose stds and residual actions) on
two environments of one config: one with the cache off (every prefix simulated), one with
it on (the first episode records the prefix, later ones restore it).
"""

from __future__ import annotations

import numpy as np
import pytest

from rfl.config import compose_config
from rfl.control.fsm import State
from rfl.sim import build_env
from rfl.sim import task as task_module
from rfl.sim.prefix import ENV_SWITCH

EVAL_STDS = (0.015, 0.1)  # uncertainty=both, eval: m, rad


def _simulating(env):
    env.task.prefix_cache.off_reason = "simulated for the comparison"
    return env


def _episode(env, seed: int, trace: bool, stds=EVAL_STDS) -> dict:
    """One episode through the policy's view, with seeded random residual actions."""
    env.random_state.seed(seed)
    env.task.set_uncertainty(*stds)
    if trace:
        env.task.start_trace()
    timestep, reset_steps = env.reset_to_policy()
    rng = np.random.default_rng(seed)
    dim = env.action_spec().shape[0]
    steps, rewards = [reset_steps], [timestep.reward]
    while not timestep.last():
        timestep, n = env.step_to_policy(rng.uniform(-0.5, 0.5, dim))
        steps.append(n)
        rewards.append(timestep.reward)
    task, data = env.task, env.physics.data
    return {
        "trace": task.trace(),
        "stats": task.stats.copy(),
        "state_steps": task.state_steps.copy(),
        "steps": np.array(steps),
        "rewards": np.array(rewards, float),
        "final": (task.fsm.state, task.fsm.error, task.success, task.fault),
        "hole": np.concatenate([task.hole_pose.offset_m, task.hole_pose.tilt_rad]),
        "physics": np.concatenate([data.qpos, data.qvel, data.qacc_warmstart, data.sensordata]),
        "time": data.time,
        "random_state": env.random_state.get_state()[1].copy(),
    }


def _assert_same(simulated: dict, cached: dict) -> None:
    assert simulated.keys() == cached.keys()
    for key, value in simulated.items():
        if key == "final":
            assert value == cached[key], key
        else:
            np.testing.assert_array_equal(value, cached[key], err_msg=key, strict=True)


@pytest.mark.parametrize(
    "controller,residual",
    [("adaptive", "hybrid"), ("impedance", "hybrid"), ("adaptive", "pose_feedback"),
     ("impedance", "effort")],
)  # fmt: skip
def test_cached_prefix_episodes_are_the_simulated_ones_bit_for_bit(controller, residual):
    cfg = compose_config([f"controller={controller}", f"residual={residual}"])
    simulated, cached = _simulating(build_env(cfg)), build_env(cfg)
    for seed in range(4):
        trace = seed % 2 == 1  # the recording episode (seed 0) runs without a user trace
        _assert_same(_episode(simulated, seed, trace), _episode(cached, seed, trace))
    assert simulated.task.prefix_cache.restored == 0
    assert cached.task.prefix_cache.restored == 3  # every episode after the recording
    assert cached.task.prefix_cache.off_reason is None
    assert cached.task.prefix_cache.restored_steps > 3 * 2000  # into find_contact


def test_restored_episodes_count_the_replaced_physics_steps():
    cfg = compose_config([])
    env = build_env(cfg)
    _episode(env, 0, trace=False)
    result = _episode(env, 1, trace=True)
    cache = env.task.prefix_cache
    assert cache.restored == 1
    assert cache.restored_steps > result["state_steps"][State.MOVE_TO_PREINSERT] > 1800
    assert result["stats"][3] == len(result["trace"])  # STAT_PHYSICS_STEPS: every step
    assert result["steps"][0] > cache.restored_steps / 25  # control steps, restored ones too


def test_a_fixture_in_the_prefix_path_is_simulated(monkeypatch):
    cfg = compose_config([])
    simulated, cached = _simulating(build_env(cfg)), build_env(cfg)
    _assert_same(_episode(simulated, 0, True), _episode(cached, 0, True))  # records
    plain = _episode(simulated, 1, True)
    sample = task_module.sample_hole_pose

    def lifted(*args, **kwargs):  # the fixture 3 cm higher: the peg's pre-insert pose in it
        pose = sample(*args, **kwargs)
        pose.pos_m[2] += 0.03
        return pose

    cache = cached.task.prefix_cache
    _episode(cached, 1, True)
    full = cache.restored_steps
    monkeypatch.setattr(task_module, "sample_hole_pose", lifted)
    expected = _episode(simulated, 1, True)
    _assert_same(expected, _episode(cached, 1, True))
    restored = cache.restored_steps - full
    assert restored < full  # it stopped short of the fixture
    assert not np.array_equal(expected["trace"][:full], plain["trace"][:full])
    assert np.array_equal(expected["trace"][:restored], plain["trace"][:restored])


@pytest.mark.parametrize(
    "overrides",
    [["variant=joint_feedback_preinsert"], ["experiment=fig3_vision", "variant=effort_b10"]],
)
def test_the_cache_is_off_where_the_policy_acts_in_move_to_preinsert(overrides):
    env = build_env(compose_config(overrides))
    assert env.task.prefix_cache.off_reason == "the policy acts in move_to_preinsert"
    _episode(env, 0, trace=False)
    _episode(env, 1, trace=False)
    assert not env.task.prefix_cache.ready and env.task.prefix_cache.restored == 0


def test_the_environment_switch_turns_the_cache_off(monkeypatch):
    monkeypatch.setenv(ENV_SWITCH, "0")
    env = build_env(compose_config([]))
    assert env.task.prefix_cache.off_reason == f"{ENV_SWITCH}=0"


def test_plain_reset_and_step_always_simulate():
    env = build_env(compose_config([]))
    _episode(env, 0, trace=False)
    assert env.task.prefix_cache.ready
    env.reset()
    assert env.task.fsm.state == State.MOVE_TO_PREINSERT and env.physics.data.time == 0.0


def test_training_episodes_are_the_same_with_and_without_the_cache():
    from rfl.learn.rollout import EpisodeJob, EpisodeRunner

    cfg = compose_config([])
    runners = [EpisodeRunner(cfg), EpisodeRunner(cfg)]
    _simulating(runners[0].env)
    jobs = [
        EpisodeJob("train", 0, 0, 0.007, 0.05),
        EpisodeJob("train", 1, 0, 0.015, 0.1),
        EpisodeJob("eval", 1000, 0, *EVAL_STDS),
        EpisodeJob("train", 2, 0, 0.015, 0.1, inject="divergence"),
    ]
    for job in jobs:
        simulated, cached = (runner.run(job) for runner in runners)
        for name in ("obs", "actions", "log_probs", "values", "rewards"):
            np.testing.assert_array_equal(getattr(simulated, name), getattr(cached, name))
        for name in ("final_value", "success", "fault", "policy_steps", "physics_steps"):
            assert getattr(simulated, name) == getattr(cached, name), name
    assert runners[1].env.task.prefix_cache.restored == len(jobs) - 1


def test_run_episode_rows_are_the_same_with_and_without_the_cache():
    from rfl.sim.episode import run_episode

    cfg = compose_config(["controller=impedance"])
    simulated, cached = _simulating(build_env(cfg)), build_env(cfg)
    for episode in range(3):
        rows = []
        for env in (simulated, cached):
            env.task.set_uncertainty(*EVAL_STDS)
            row = run_episode(env, episode, 0).row
            rows.append({k: v for k, v in row.items() if k != "wall_s"})
        assert rows[0] == rows[1]
    assert cached.task.prefix_cache.restored == 2


def test_advance_to_policy_refuses_a_stepped_episode():
    env = build_env(compose_config([]))
    timestep = env.reset()
    env.step(np.zeros(14))
    with pytest.raises(ValueError, match="follow reset"):
        env.advance_to_policy(timestep)
