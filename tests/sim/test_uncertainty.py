"""Hole-pose sampling: seeded, Gaussian with the configured std, pivot fixed."""

from __future__ import annotations

import numpy as np
import pytest

from rfl.sim import build_env
from rfl.sim.geometry import rotvec_from_quat
from rfl.sim.uncertainty import sample_hole_pose


def _episode_starts(env, n):
    poses, qpos = [], []
    for _ in range(n):
        env.reset()
        pose = env.task.hole_pose
        poses.append(np.concatenate([pose.offset_m, pose.tilt_rad]))
        qpos.append(env.physics.data.qpos.copy())
    return np.array(poses), np.array(qpos)


def test_same_seed_same_hole_poses_and_states_other_seed_differs(make_cfg):
    a, qa = _episode_starts(build_env(make_cfg("seed=3", "uncertainty=both"), raw_torque=True), 5)
    b, qb = _episode_starts(build_env(make_cfg("seed=3", "uncertainty=both"), raw_torque=True), 5)
    c, _ = _episode_starts(build_env(make_cfg("seed=4", "uncertainty=both"), raw_torque=True), 5)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(qa, qb)
    assert not np.allclose(a, c)


@pytest.mark.slow
def test_500_resets_match_the_configured_std_and_the_pivot_stays_fixed(make_cfg):
    env = build_env(make_cfg("seed=0"), pos_std_m=0.012, ori_std_rad=0.08, raw_torque=True)
    offsets, tilts = [], []
    for _ in range(500):
        env.reset()
        physics = env.physics
        pose = env.task.hole_pose
        entry = physics.named.data.site_xpos["hole/entry"]
        # The pivot (centre of the upper face) is where the sampled position says, at the
        # nominal height, whatever the tilt.
        np.testing.assert_allclose(
            entry, [0.5 + pose.offset_m[0], pose.offset_m[1], 0.10], atol=1e-12
        )
        xquat = physics.named.data.xquat["hole/"]
        tilt = rotvec_from_quat(xquat)
        np.testing.assert_allclose(tilt[:2], pose.tilt_rad, atol=1e-9)
        assert abs(tilt[2]) < 1e-12  # about horizontal axes only
        offsets.append(pose.offset_m)
        tilts.append(tilt[:2])
    offsets, tilts = np.array(offsets), np.array(tilts)
    np.testing.assert_allclose(offsets.std(axis=0), 0.012, rtol=0.10)
    np.testing.assert_allclose(tilts.std(axis=0), 0.08, rtol=0.10)
    assert np.all(np.abs(offsets.mean(axis=0)) < 3 * 0.012 / np.sqrt(500))


def test_orientation_only_keeps_the_pivot_at_the_nominal_position(make_cfg):
    env = build_env(make_cfg("uncertainty=orientation"), raw_torque=True)
    for _ in range(10):
        env.reset()
        np.testing.assert_allclose(
            env.physics.named.data.site_xpos["hole/entry"], [0.5, 0.0, 0.10], atol=1e-12
        )
        assert np.any(env.task.hole_pose.tilt_rad != 0)


def test_sampler_rejects_a_negative_std():
    with pytest.raises(ValueError, match="pos_std_m"):
        sample_hole_pose(np.zeros(3), -0.01, 0.0, np.random.RandomState(0))
