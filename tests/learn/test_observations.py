"""The policy's observations: layout, frames, taring, the contact reference, the camera."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfl.config import compose_config
from rfl.control.fsm import State
from rfl.learn.observations import (
    FORCE_SCALE_N,
    POS_CLIP,
    STATE_DIM,
    TORQUE_SCALE_NM,
    ObservationBuilder,
    euler_xyz,
    position_scale_m,
)
from rfl.sim import build_env

NO_ACTION = np.zeros(0)
WRENCH_SCALE = np.array([FORCE_SCALE_N] * 3 + [TORQUE_SCALE_NM] * 3)


def unscaled_wrench(obs: np.ndarray) -> np.ndarray:
    """Force (N) and torque (Nm) of a state vector."""
    return obs[6:12].astype(float) * WRENCH_SCALE


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def nominal():
    """The plain controller (residual=none) with the hole at its nominal pose."""
    cfg = compose_config(["uncertainty=none", "residual=none"])
    return cfg, build_env(cfg)


def run_until(env, builder, stop) -> list[tuple[State, np.ndarray]]:
    """Reset, then control steps until ``stop(env)`` or the end; (state, observation) each."""
    ts = env.reset()
    builder.reset(env)
    out = [(env.task.fsm.state, builder(env)["observation"])]
    while not ts.last() and not stop(env):
        ts = env.step(NO_ACTION)
        out.append((env.task.fsm.state, builder(env)["observation"]))
    return out


def test_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="unknown observation kind 'depth'"):
        ObservationBuilder(compose_config(["uncertainty=none"]), "depth")


def test_a_builder_must_be_reset_before_use(nominal):
    cfg, env = nominal
    env.reset()
    with pytest.raises(RuntimeError, match="reset"):
        ObservationBuilder(cfg, "proprio")(env)


def test_euler_angles_are_extrinsic_xyz():
    a, b, c = 0.1, -0.2, 0.3
    np.testing.assert_allclose(euler_xyz(rot_z(c) @ rot_y(b) @ rot_x(a)), [a, b, c], atol=1e-12)
    np.testing.assert_allclose(euler_xyz(np.eye(3)), 0.0, atol=0.0)


def test_proprio_shapes_dtypes_and_specs(nominal):
    cfg, env = nominal
    builder = ObservationBuilder(cfg, "proprio")
    env.reset()
    builder.reset(env)
    obs = builder(env)
    assert set(obs) == set(builder.specs) == {"observation"}
    assert obs["observation"].shape == (STATE_DIM,) == builder.specs["observation"].shape
    assert obs["observation"].dtype == np.float32 == builder.specs["observation"].dtype
    assert np.all(np.isfinite(obs["observation"]))


def test_the_first_observation_does_not_depend_on_the_hidden_hole_pose():
    cfg = compose_config(["uncertainty=both", "residual=none"])
    env = build_env(cfg)
    states, poses = [], []
    for kind in ("proprio", "vision"):
        builder = ObservationBuilder(cfg, kind)
        for _ in range(2):
            env.reset()
            builder.reset(env)
            states.append(builder.state(env))
            poses.append(env.task.hole_pose.pos_m.copy())
        builder.close()
    assert not np.array_equal(poses[0], poses[1])  # two different hole poses
    np.testing.assert_array_equal(states[0], states[1])
    np.testing.assert_array_equal(states[2], states[3])


def test_position_is_relative_to_preinsert_then_to_the_first_contact(nominal):
    cfg, env = nominal
    builder = ObservationBuilder(cfg, "proprio")
    steps = run_until(env, builder, lambda e: e.task.fsm.state == State.FORCE_ALIGNMENT)
    states = [s for s, _ in steps]
    # Start: the tcp is above the pre-insert point (~0.24 m higher), peg pointing down.
    first = steps[0][1]
    assert 0.2 < first[2] < 0.3 and np.linalg.norm(first[:2]) < 0.02
    np.testing.assert_allclose(first[3:6], 0.0, atol=1e-3)
    # Settled at the pre-insert pose: position ~0, peg tilted 0.3 rad about the world y.
    at_preinsert = steps[states.index(State.FIND_CONTACT)][1]
    assert np.linalg.norm(at_preinsert[:3]) < cfg.fsm.pose_tol_m
    np.testing.assert_allclose(at_preinsert[3:6], [0.0, cfg.fsm.preinsert_tilt_rad, 0.0], atol=0.01)
    # The control step of the first contact: relative to where it happened, so ~0.
    i = states.index(State.SEARCH_HOLE)
    assert steps[i - 1][1][2] < -0.015  # it moved down ~2 cm from the pre-insert point
    assert builder.contacted(env)
    assert np.linalg.norm(steps[i][1][:3]) < 1e-3


def test_contact_found_turns_true_at_the_first_contact_and_stays(nominal):
    _, env = nominal
    env.reset()
    start = env.task.contact_pos_m.copy()  # the start pose until the first contact
    seen = []
    ts = env.reset()
    while not ts.last():
        seen.append((env.task.fsm.state, env.task.contact_found))
        if not env.task.contact_found:
            np.testing.assert_array_equal(env.task.contact_pos_m, start)
        ts = env.step(NO_ACTION)
    flags = [found for _, found in seen]
    first = flags.index(True)
    assert seen[first][0] == State.SEARCH_HOLE and not any(flags[:first]) and all(flags[first:])
    assert not np.array_equal(env.task.contact_pos_m, start)
    env.reset()
    assert not env.task.contact_found  # a reset clears it


def test_position_entries_are_divided_by_pos_scale_and_clipped(nominal):
    cfg, env = nominal
    metres = ObservationBuilder(cfg, "proprio", pos_scale_m=1.0)
    scaled = ObservationBuilder(cfg, "proprio", pos_scale_m=0.01)
    env.reset()
    raw, out = [], []
    for builder in (metres, scaled):
        builder.reset(env)
    for _ in range(80):  # the approach: from ~0.24 m above the pre-insert point downwards
        raw.append(metres(env)["observation"])
        out.append(scaled(env)["observation"])
        env.step(NO_ACTION)
    raw, out = np.array(raw, float), np.array(out, float)
    assert np.abs(raw[:, :3]).max() > 0.1 > np.abs(raw[-1, :3]).max()  # both sides of 10 cm
    np.testing.assert_allclose(
        out[:, :3], np.clip(raw[:, :3] / 0.01, -POS_CLIP, POS_CLIP), rtol=1e-5
    )
    np.testing.assert_array_equal(out[:, 3:], raw[:, 3:])  # only the position is scaled


def test_position_scale_is_read_from_the_config_and_is_metres_for_older_configs():
    from omegaconf import OmegaConf

    assert position_scale_m(compose_config(["observation.pos_scale_m=0.01"])) == 0.01
    older = OmegaConf.create({"observation": {"name": "proprio"}})  # before the key existed
    assert position_scale_m(older) == 1.0


@pytest.mark.parametrize("scale", [0.0, -0.01, float("nan")])
def test_a_non_positive_pos_scale_is_refused(scale):
    from rfl.errors import ConfigError

    with pytest.raises(ConfigError, match=r"observation\.pos_scale_m"):
        ObservationBuilder(compose_config(["uncertainty=none"]), "proprio", pos_scale_m=scale)


def test_wrench_is_tared_in_free_space(nominal):
    """Weight 0.49 N and, tilted 0.3 rad, a 0.01 Nm moment about the sensor: both tared."""
    cfg, env = nominal
    builder = ObservationBuilder(cfg, "proprio")
    steps = run_until(env, builder, lambda e: e.task.fsm.state == State.SEARCH_HOLE)
    free = [unscaled_wrench(o) for s, o in steps[10:] if s == State.FIND_CONTACT][:20]
    assert len(free) == 20
    free = np.array(free)
    assert np.abs(free[:, :3]).max() < 0.05  # N
    assert np.abs(free[:, 3:]).max() < 0.002  # Nm


def test_pressing_shows_along_the_tcp_z_axis():
    """During the spiral search the controller presses with 8 N; in the tcp frame (z out of
    the peg's tip) the environment's force on the peg is about -8 N. Single readings
    chatter between ~0 and ~25 N (stiff contact), and one episode's mean lies anywhere in
    -4.9 to -9.3 N (seeds 0-5; its lateral force up to 11.5 N where the peg rubs the rim),
    so compare the mean over the search readings of five episodes."""
    search = []
    for seed in range(5):
        cfg = compose_config(["uncertainty=position", f"seed={seed}", "residual=none"])
        env = build_env(cfg)
        builder = ObservationBuilder(cfg, "proprio")
        steps = run_until(env, builder, lambda e: False)
        search += [unscaled_wrench(o) for s, o in steps if s == State.SEARCH_HOLE]
    assert len(search) > 100
    mean = np.mean(search, axis=0)
    assert -10.0 < mean[2] < -6.0
    assert abs(mean[2]) > np.abs(mean[:2]).max()
    assert np.abs(mean[3:]).max() < 0.5


def test_non_finite_state_is_written_as_zero(nominal):
    cfg, env = nominal
    builder = ObservationBuilder(cfg, "proprio")
    env.reset()
    builder.reset(env)
    env.physics.data.qpos[:7] = np.nan
    obs = builder(env)["observation"]
    env.reset()
    assert np.all(np.isfinite(obs))
    np.testing.assert_array_equal(obs[:6], 0.0)


@pytest.mark.slow
def test_vision_observation_renders_the_hand_camera(nominal):
    cfg, env = nominal
    builder = ObservationBuilder(cfg, "vision")
    specs = builder.specs
    assert specs["pixels"].shape == (84, 84, 3) and specs["pixels"].dtype == np.uint8
    steps = []
    ts = env.reset()
    builder.reset(env)
    for _ in range(60):  # the approach: the camera moves ~0.2 m down towards the hole
        steps.append(builder(env))
        ts = env.step(NO_ACTION)
    assert not ts.last()
    first, last = steps[0], steps[-1]
    assert set(first) == {"pixels", "observation"}
    for obs in (first, last):
        assert obs["pixels"].shape == (84, 84, 3) and obs["pixels"].dtype == np.uint8
        assert obs["observation"].shape == (STATE_DIM,) and obs["observation"].dtype == np.float32
        assert len(np.unique(obs["pixels"].reshape(-1, 3), axis=0)) > 50
        assert obs["pixels"].std() > 10
    assert np.abs(first["pixels"].astype(int) - last["pixels"].astype(int)).mean() > 1
    assert first["pixels"] is not last["pixels"]  # fresh copies, not the renderer's buffer
    # State: absolute position minus the nominal hole position.
    tcp = env.physics.named.data.site_xpos["panda/peg/tcp"]
    hole = np.asarray(cfg.world.hole_nominal_pos_m)
    np.testing.assert_allclose(builder(env)["observation"][:3], tcp - hole, atol=1e-5)
    # A second reset rebinds (same physics: the renderer is kept) and renders again.
    env.reset()
    builder.reset(env)
    np.testing.assert_array_equal(builder(env)["pixels"], first["pixels"])
    builder.close()


def test_privileged_entries_are_the_hidden_hole_pose_and_the_elapsed_time():
    from rfl.learn.observations import (
        PRIVILEGED_DIM,
        PRIVILEGED_POS_SCALE_M,
        PRIVILEGED_TILT_SCALE_RAD,
    )

    cfg = compose_config(["uncertainty=both", "residual=none", "model.privileged_critic=true"])
    env = build_env(cfg)
    env.random_state.seed(3)
    privileged = ObservationBuilder(cfg, "proprio")
    plain = ObservationBuilder(cfg, "proprio", privileged=False)
    assert privileged.specs["observation"].shape == (STATE_DIM + PRIVILEGED_DIM,)
    assert plain.specs["observation"].shape == (STATE_DIM,)
    env.reset()
    for builder in (privileged, plain):
        builder.reset(env)
    hole = env.task.hole_pose
    assert np.linalg.norm(hole.offset_m) > 0 and np.linalg.norm(hole.tilt_rad) > 0
    for _ in range(3):
        env.step(NO_ACTION)
    out, ref = privileged(env)["observation"], plain(env)["observation"]
    np.testing.assert_array_equal(out[:STATE_DIM], ref)  # the policy's part is unchanged
    tcp = env.physics.named.data.site_xpos["panda/peg/tcp"]
    np.testing.assert_allclose(
        out[STATE_DIM : STATE_DIM + 3],
        np.clip((hole.pos_m - tcp) / PRIVILEGED_POS_SCALE_M, -POS_CLIP, POS_CLIP),
        atol=1e-4,
    )
    np.testing.assert_allclose(
        out[STATE_DIM + 3 : STATE_DIM + 5], hole.tilt_rad / PRIVILEGED_TILT_SCALE_RAD, rtol=1e-6
    )
    assert out[-1] == pytest.approx(env.physics.data.time / cfg.world.time_limit_s, rel=1e-6)
    assert 0.0 < out[-1] < 1.0
