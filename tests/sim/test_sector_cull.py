"""The cull of peg-sector pairs (``rfl.sim.sector_cull``) leaves every episode bit for bit.

The comparisons run the same episodes (seeds, hole-pose stds, random residual actions) on
two environments of one config, one with the cull switched off; the other checks hold the
cull's own claims: a culled sector is farther from the peg than the margin, a sector in
contact is never culled, and the model's bits are MuJoCo's own between control periods.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from rfl.config import compose_config
from rfl.sim import build_env
from rfl.sim.sector_cull import ENV_SWITCH, MARGIN_M, SectorCull, cull_sectors, restore_sectors
from tests.sim.test_prefix import _assert_same, _episode

STDS = ((0.015, 0.1), (0.004, 0.03))  # the evaluation stds of uncertainty=both; smaller ones


def _unculled(env):
    env.task.switch_off_sector_cull("off for the comparison")
    return env


@pytest.mark.parametrize(
    "controller,residual",
    [("adaptive", "hybrid"), ("impedance", "effort"), ("adaptive", "pose_feedback")],
)
def test_culled_episodes_are_the_unculled_ones_bit_for_bit(controller, residual):
    cfg = compose_config([f"controller={controller}", f"residual={residual}"])
    unculled, culled = _unculled(build_env(cfg)), build_env(cfg)
    for seed in range(4):
        stds = STDS[seed % 2]
        _assert_same(_episode(unculled, seed, True, stds), _episode(culled, seed, True, stds))
    assert culled.task.sector_cull.enabled
    assert not unculled.task.sector_cull.enabled
    assert unculled.task.sector_cull.arrays.geoms.size == 0


def _checked_states(env, episodes: int = 3):
    """For the state after every control period of ``episodes`` random episodes, checked
    while the episode's hole pose is in the model: (culled sector geoms, geoms in contact,
    the culled sectors' distances to the peg in m)."""
    rng = np.random.default_rng(0)
    for seed in range(episodes):
        env.random_state.seed(seed)
        env.task.set_uncertainty(*STDS[0])
        timestep, _ = env.reset_to_policy()
        states = []
        while not timestep.last():
            timestep = env.step(rng.uniform(-0.5, 0.5, env.action_spec().shape[0]))
            states.append(env.physics.data.qpos.copy())
        yield from (_check(env, qpos) for qpos in states)


def _check(env, qpos: np.ndarray):
    task, model = env.task, env.physics.model.ptr
    cull = task.sector_cull.arrays
    peg = env.physics.bind(task.peg.shaft).element_id
    scratch = mujoco.MjData(model)
    scratch.qpos[:] = qpos
    mujoco.mj_forward(model, scratch)
    cull_sectors(scratch.qpos[:7].copy(), task.controller.tcp_offset_m, cull)
    culled = [int(g) for k, g in enumerate(cull.geoms) if cull.geom_contype[g] != cull.bits[k, 0]]
    restore_sectors(cull)
    touching = {
        int(g)
        for i in range(scratch.ncon)
        for g in (scratch.contact.geom1[i], scratch.contact.geom2[i])
    }
    distances = [mujoco.mj_geomDistance(model, scratch, peg, g, 0.01, None) for g in culled]
    return culled, touching, distances


def test_a_culled_sector_is_beyond_the_margin_and_never_in_contact():
    env = build_env(compose_config(["residual=hybrid"]))
    culled_in_contact_states = 0
    for culled, touching, distances in _checked_states(env):
        assert not set(culled) & touching
        assert all(d > MARGIN_M * (1 - 1e-6) for d in distances), min(distances)
        if touching & set(int(g) for g in env.task.sector_cull.arrays.geoms):
            culled_in_contact_states += len(culled) > 0
    assert culled_in_contact_states > 50  # the peg in the bore: most sectors culled


def test_the_model_has_its_own_bits_between_control_periods():
    env = build_env(compose_config([]))
    model = env.physics.model.ptr
    env.reset()
    contype, conaffinity = model.geom_contype.copy(), model.geom_conaffinity.copy()
    timestep = env.reset()
    for _ in range(200):
        if timestep.last():
            break
        timestep = env.step(np.zeros(env.action_spec().shape))
        np.testing.assert_array_equal(model.geom_contype, contype)
        np.testing.assert_array_equal(model.geom_conaffinity, conaffinity)


def test_the_cull_is_off_where_it_would_not_be_exact(monkeypatch):
    env = build_env(compose_config([]))
    task, physics = env.task, env.physics
    model = physics.model.ptr
    args = dict(
        peg_geom=physics.bind(task.peg.shaft).element_id,
        tcp_site=model.site("panda/peg/tcp").id,
        tcp_offset_m=task.controller.tcp_offset_m,
        fixture_body=physics.bind(task.hole.body).element_id,
        sector_geoms=[physics.bind(g).element_id for g in task.hole.sector_geoms],
        inner_radius_m=task.hole.diameter_m / 2,
        half_width_m=task.hole.half_width_m,
        depth_m=task.hole.depth_m,
    )
    data = physics.data.ptr
    assert SectorCull(model, data, **args).off_reason is None
    monkeypatch.setenv(ENV_SWITCH, "0")
    assert SectorCull(model, data, **args).off_reason == f"{ENV_SWITCH}=0"
    monkeypatch.delenv(ENV_SWITCH)
    link = physics.bind(task.panda.mjcf_model.find("geom", "link7_body")).element_id
    model.geom_contype[link] = 1  # an arm link that shares the peg's bit
    assert "another geom" in SectorCull(model, data, **args).off_reason
    model.geom_contype[link] = 2
    model.geom_margin[args["peg_geom"]] = 0.001
    assert "margin" in SectorCull(model, data, **args).off_reason
    model.geom_margin[args["peg_geom"]] = 0.0
    wrong_peg = dict(args, tcp_offset_m=args["tcp_offset_m"] + 0.001)
    assert "kinematics" in SectorCull(model, data, **wrong_peg).off_reason
