"""The world compiles, runs without MuJoCo warnings, and has the paper's dimensions."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from rfl.benchmarks.render_threads import random_arm_poses
from rfl.learn.observations import HAND_CAMERA
from rfl.sim import build_env
from rfl.sim.panda import TORQUE_LIMITS_NM
from rfl.sim.render import CameraRenderer


def test_timesteps_and_seeded_random_state(make_cfg):
    env = build_env(make_cfg("seed=7"), raw_torque=True)
    assert env.physics.model.opt.timestep == pytest.approx(0.001)
    assert env.control_timestep() == pytest.approx(0.025)
    assert env.random_state.get_state()[1][0] == np.random.RandomState(7).get_state()[1][0]


def test_one_second_of_random_torques_raises_no_mujoco_warning(make_cfg):
    """Menagerie-style: step under pseudo-random control, fail on any warning."""
    env = build_env(make_cfg("uncertainty=both"), raw_torque=True)
    env.reset()
    rng = np.random.default_rng(0)
    model, data = env.physics.model.ptr, env.physics.data.ptr
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 1], TORQUE_LIMITS_NM)
    for _ in range(1000):
        data.ctrl[:] = rng.uniform(-1, 1, size=7) * TORQUE_LIMITS_NM
        mujoco.mj_step(model, data)
    warnings = {mujoco.mjtWarning(i).name: w.number for i, w in enumerate(data.warning) if w.number}
    assert warnings == {}
    assert np.all(np.isfinite(data.qpos))


def test_composer_step_with_zero_torque_holds_the_arm(make_cfg):
    """Gravity is compensated below the torque interface: zero torque, arm stays put."""
    env = build_env(make_cfg("uncertainty=none"), raw_torque=True)
    ts = env.reset()
    q0 = ts.observation["panda/joint_positions"].copy()
    for _ in range(40):
        ts = env.step(np.zeros(7))
    np.testing.assert_allclose(ts.observation["panda/joint_positions"], q0, atol=1e-6)
    assert set(ts.observation) >= {
        "panda/joint_positions",
        "panda/joint_velocities",
        "panda/joint_torques",
        "panda/peg/wrist_force",
        "panda/peg/wrist_torque",
    }


def test_peg_and_bore_have_the_papers_dimensions(make_cfg):
    env = build_env(make_cfg(), raw_torque=True)
    model = env.physics.model.ptr
    peg = model.geom("panda/peg/peg_shaft")
    assert peg.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert 2 * peg.size[0] == pytest.approx(0.025)
    assert 2 * peg.size[1] == pytest.approx(0.070)
    # tcp at the peg's tip, 70 mm from the flange.
    tcp = model.site("panda/peg/tcp")
    assert tcp.pos[2] == pytest.approx(0.070)
    # The bore: inscribed radius of the sectors' inner faces, measured on the compiled meshes.
    names = [model.geom(i).name for i in range(model.ngeom)]
    sector_ids = [i for i, n in enumerate(names) if n.startswith("hole/hole_sector")]
    assert len(sector_ids) == 24
    inscribed = []
    for gid in sector_ids:
        mesh = model.mesh(model.geom_dataid[gid])
        start, count = mesh.vertadr[0], mesh.vertnum[0]
        verts = model.mesh_vert[start : start + count]
        # Mesh vertices are stored in the mesh frame; bring them to the fixture frame.
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[gid])
        verts = verts @ rot.reshape(3, 3).T + model.geom_pos[gid]
        radii = np.hypot(verts[:, 0], verts[:, 1])
        inner = verts[radii < radii.min() + 1e-6]
        midpoint = inner[:, :2].mean(axis=0)
        inscribed.append(np.hypot(*midpoint))
        assert verts[:, 2].min() == pytest.approx(-0.040, abs=1e-9)  # bore depth
    assert 2 * min(inscribed) == pytest.approx(0.0258, abs=1e-9)
    assert 2 * max(inscribed) == pytest.approx(0.0258, abs=1e-9)
    names = [model.geom(i).name for i in range(model.ngeom)]
    assert all(n.split("/")[-1].startswith("hole") for n in names if n.startswith("hole/"))
    assert all(n.split("/")[-1].startswith("peg") for n in names if "/peg/" in n)


def test_goal_site_is_at_the_bottom_of_the_bore(make_cfg):
    env = build_env(make_cfg("uncertainty=none"), raw_torque=True)
    env.reset()
    goal = env.physics.named.data.site_xpos["hole/goal"]
    np.testing.assert_allclose(goal, [0.5, 0.0, 0.10 - 0.040], atol=1e-12)


def test_hand_camera_renders_an_84x84_image_of_the_scene(make_cfg):
    env = build_env(make_cfg("uncertainty=none"), raw_torque=True)
    env.reset()
    renderer = CameraRenderer(env.physics, HAND_CAMERA, 84)
    frame = renderer.render()
    renderer.close()
    assert frame.shape == (84, 84, 3) and frame.dtype == np.uint8
    # Not a blank image: the peg, the fixture and the floor have different colours.
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50
    assert math.isclose(frame.std(), frame.std()) and frame.std() > 10


def test_a_frame_sized_offscreen_buffer_renders_the_same_pixels(make_cfg):
    env = build_env(make_cfg("uncertainty=none"), raw_torque=True)
    env.reset()
    model = env.physics.model.ptr
    model_buffer = (model.vis.global_.offwidth, model.vis.global_.offheight)
    sized, unsized = (
        CameraRenderer(env.physics, HAND_CAMERA, 84, frame_sized_buffer=flag)
        for flag in (True, False)
    )
    assert (model.vis.global_.offwidth, model.vis.global_.offheight) == model_buffer
    contexts = (sized._renderer._mjr_context, unsized._renderer._mjr_context)
    assert [(c.offWidth, c.offHeight) for c in contexts] == [(84, 84), model_buffer]
    for _ in random_arm_poses(env.physics, 5, seed=3):
        np.testing.assert_array_equal(sized.render(), unsized.render())
    assert len(np.unique(sized.render().reshape(-1, 3), axis=0)) > 50
    sized.close()
    unsized.close()


def test_import_rfl_renders_in_the_calling_thread_unless_told_otherwise():
    code = "import os, rfl; print(os.environ['LP_NUM_THREADS'])"
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    default = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    env["LP_NUM_THREADS"] = "3"
    chosen = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert (default.stdout.split(), chosen.stdout.split()) == (["0"], ["3"])


def test_frames_and_vision_episodes_do_not_depend_on_llvmpipe_threads():
    from rfl.benchmarks.render_threads import in_subprocess

    in_thread, threaded = in_subprocess(0, episodes=1), in_subprocess(2, episodes=1)
    assert in_thread["sha256"] == threaded["sha256"]


def test_random_arm_poses_are_seeded_and_restore_the_arm(make_cfg):
    env = build_env(make_cfg("uncertainty=none"), raw_torque=True)
    env.reset()
    qpos = env.physics.data.qpos.copy()
    runs = []
    for _ in range(2):
        poses = []
        for _ in random_arm_poses(env.physics, 3, seed=1):
            poses.append(env.physics.data.qpos[:7].copy())
        runs.append(np.array(poses))
        np.testing.assert_array_equal(env.physics.data.qpos, qpos)
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.all(np.abs(runs[0] - qpos[:7]) > 0) and np.all(np.abs(runs[0] - qpos[:7]) < 0.3)
