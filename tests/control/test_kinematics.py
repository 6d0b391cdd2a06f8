"""The controller's kinematic model against the simulator (issue: controller kinematics)."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numba
import numpy as np
import pytest

import rfl  # noqa: F401  (sets MUJOCO_GL before mujoco is imported)
from rfl import panda_spec
from rfl.benchmarks.kinematics import kinematics_figures
from rfl.config import compose_config
from rfl.control import kinematics as kin
from rfl.control.jit_cache import recompile_if_stale
from rfl.control.kinematics import (
    JOINT_LOWER_RAD,
    JOINT_UPPER_RAD,
    PandaKinematics,
    fk_jacobian_tcp,
    fk_tcp,
    ik_dls,
    ik_dls_ws,
    jacobian_tcp,
    orientation_error,
)
from rfl.errors import MJCFError, RflError
from rfl.sim import build_env
from rfl.sim import panda as sim_panda

PEG_LENGTH_M = 0.070
HOME_Q = np.array([0.0, -0.1, 0.0, -2.2, 0.0, 2.1, math.pi / 4])
TCP = "panda/peg/tcp"
FLANGE = "panda/flange"

# The chain as it was typed by hand from panda.xml before it was read from the file.
HAND_LINK_POS_M = np.array(
    [
        [0.0, 0.0, 0.333],
        [0.0, 0.0, 0.0],
        [0.0, -0.316, 0.0],
        [0.0825, 0.0, 0.0],
        [-0.0825, 0.384, 0.0],
        [0.0, 0.0, 0.0],
        [0.088, 0.0, 0.0],
    ]
)
HAND_LINK_QUAT = (
    (1.0, 0.0, 0.0, 0.0),
    (1.0, -1.0, 0.0, 0.0),
    (1.0, 1.0, 0.0, 0.0),
    (1.0, 1.0, 0.0, 0.0),
    (1.0, -1.0, 0.0, 0.0),
    (1.0, 1.0, 0.0, 0.0),
    (1.0, 1.0, 0.0, 0.0),
)
HAND_FLANGE_OFFSET_M = 0.107


def rotvec_to_mat(v: np.ndarray) -> np.ndarray:
    """Rodrigues' formula, written independently of the module under test."""
    th = float(np.linalg.norm(v))
    if th == 0.0:
        return np.eye(3)
    k = np.asarray(v) / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * kx + (1 - math.cos(th)) * kx @ kx


def make_env(*overrides: str):
    env = build_env(compose_config(["uncertainty=none", *overrides]))
    env.reset()
    model = env.physics.model.ptr
    for i in range(7):
        assert model.joint(f"panda/joint{i + 1}").qposadr[0] == i
        assert model.joint(f"panda/joint{i + 1}").dofadr[0] == i
    return env


@pytest.fixture(scope="module")
def env():
    return make_env()


def sim_tcp(env, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's tcp pose at q (world frame)."""
    model, data = env.physics.model.ptr, env.physics.data.ptr
    data.qpos[:7] = q
    mujoco.mj_forward(model, data)
    site = data.site(TCP)
    return site.xpos.copy(), site.xmat.reshape(3, 3).copy()


def random_q(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(JOINT_LOWER_RAD, JOINT_UPPER_RAD, size=(n, 7))


def fk(q: np.ndarray, offset: float = PEG_LENGTH_M) -> tuple[np.ndarray, np.ndarray]:
    pos, rot = np.empty(3), np.empty((3, 3))
    fk_tcp(np.ascontiguousarray(q), offset, pos, rot)
    return pos, rot


def rot_err(rd: np.ndarray, rc: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    orientation_error(np.ascontiguousarray(rd), np.ascontiguousarray(rc), out)
    return out


# --- model constants ------------------------------------------------------------------------


def test_joint_limits_are_the_simulators(env):
    np.testing.assert_array_equal(JOINT_LOWER_RAD, sim_panda.JOINT_LOWER_RAD)
    np.testing.assert_array_equal(JOINT_UPPER_RAD, sim_panda.JOINT_UPPER_RAD)
    jnt_range = env.physics.model.ptr.jnt_range[:7]
    np.testing.assert_array_equal(jnt_range[:, 0], JOINT_LOWER_RAD)
    np.testing.assert_array_equal(jnt_range[:, 1], JOINT_UPPER_RAD)


def test_compiled_code_sees_the_current_constants():
    expected = kin._constants()
    assert expected.shape == (109,)
    seen = np.empty(expected.size)
    kin._frozen_constants(seen)
    np.testing.assert_array_equal(seen, expected)


def test_a_stale_probe_recompiles_the_kernels():
    calls = []

    class Kernel:
        def recompile(self):
            calls.append(self)

    @numba.njit
    def probe(out):
        out[0] = 1.0
        out[1] = 2.0

    kernels = (Kernel(), Kernel())
    assert not recompile_if_stale(probe, np.array([1.0, 2.0]), kernels)
    assert calls == []
    assert recompile_if_stale(probe, np.array([1.0, 3.0]), kernels)
    assert calls == list(kernels)


# --- the chain read from the MJCF -----------------------------------------------------------


def test_the_chain_read_from_the_mjcf_is_bit_for_bit_the_hand_typed_one():
    pos, quat, flange = panda_spec.chain_from_mjcf()
    assert pos.dtype == np.float64 and pos.shape == (7, 3)
    assert pos.tobytes() == HAND_LINK_POS_M.tobytes()  # also the signs of the zeros
    assert np.array(quat).tobytes() == np.array(HAND_LINK_QUAT).tobytes()
    assert isinstance(flange, float) and flange == HAND_FLANGE_OFFSET_M
    assert kin._LINK_POS_M.tobytes() == HAND_LINK_POS_M.tobytes()
    assert kin.FLANGE_OFFSET_M == HAND_FLANGE_OFFSET_M


def test_the_chain_is_the_simulators_body_for_body(env):
    model = env.physics.model.ptr
    for i in range(7):
        body = model.body(f"panda/link{i + 1}")
        np.testing.assert_array_equal(body.pos, panda_spec.LINK_POS_M[i])
        quat = np.array(panda_spec.LINK_QUAT[i])
        np.testing.assert_allclose(body.quat, quat / np.linalg.norm(quat), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(model.body("panda/flange").pos, [0, 0, HAND_FLANGE_OFFSET_M])


def test_fk_equals_mujoco_flange_and_tcp_to_1e_9_at_200_random_q(env):
    model, data = env.physics.model.ptr, env.physics.data.ptr
    rng = np.random.default_rng(10)
    for q in random_q(rng, 200):
        data.qpos[:7] = q
        mujoco.mj_forward(model, data)
        pos, rot = fk(q)
        np.testing.assert_allclose(pos, data.site(TCP).xpos, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rot, data.site(TCP).xmat.reshape(3, 3), rtol=0, atol=1e-9)
        flange_pos, _ = fk(q, 0.0)  # a zero-length tool: the tcp is the flange face
        np.testing.assert_allclose(flange_pos, data.site(FLANGE).xpos, rtol=0, atol=1e-9)


def _edited_mjcf(tmp_path: Path, old: str, new: str) -> Path:
    text = panda_spec.PANDA_MJCF_PATH.read_text()
    assert text.count(old) == 1, old
    path = tmp_path / "panda.xml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            '<body name="link4" pos="0.0825 0 0" quat="1 1 0 0"',
            '<body name="link4" pos="0.0825 0 0" euler="1.5708 0 0"',
            "link4' sets euler",
        ),
        ('<joint name="joint3" ', '<joint name="joint3" axis="1 0 0" ', "joint3 must turn"),
        (
            '<default class="panda">\n      <joint axis="0 0 1"',
            '<default class="panda">\n      <joint axis="0 1 0"',
            "joint1 must turn",
        ),
        ('<joint name="joint2" ', '<joint name="joint2" pos="0 0 0.1" ', "joint2 must sit"),
        ('<joint name="joint5" ', '<joint name="joint5" type="slide" ', "joint5 must be a hinge"),
        ('<body name="link6" ', '<body name="link6b" ', "no body 'link6'"),
        ('<body name="flange" pos="0 0 0.107"', '<body name="flange" pos="0.01 0 0.107"', "flange"),
        (
            '<body name="link2" quat="1 -1 0 0"',
            '<body name="link2" quat="1 -1 0"',
            "expected 4 numbers",
        ),
    ],
)
def test_an_mjcf_of_another_form_is_refused_naming_the_element(tmp_path, old, new, message):
    path = _edited_mjcf(tmp_path, old, new)
    with pytest.raises(MJCFError, match=message) as raised:
        panda_spec.chain_from_mjcf(path)
    assert isinstance(raised.value, RflError) and isinstance(raised.value, ValueError)


def test_the_chain_follows_an_edited_mjcf(tmp_path):
    path = _edited_mjcf(
        tmp_path, '<body name="link3" pos="0 -0.316 0"', '<body name="link3" pos="0 -0.3 0"'
    )
    pos, _, _ = panda_spec.chain_from_mjcf(path)
    assert pos[2].tolist() == [0.0, -0.3, 0.0]


# --- forward kinematics ---------------------------------------------------------------------


def test_fk_equals_the_simulated_tcp_at_50_random_q(env):
    rng = np.random.default_rng(0)
    for q in random_q(rng, 50):
        pos, rot = fk(q)
        sim_pos, sim_rot = sim_tcp(env, q)
        np.testing.assert_allclose(pos, sim_pos, rtol=0, atol=1e-6)
        np.testing.assert_allclose(rot, sim_rot, rtol=0, atol=1e-6)


def test_fk_at_home_points_the_peg_down(env):
    pos, rot = fk(HOME_Q)
    np.testing.assert_allclose(rot[:, 2], [0.0, 0.0, -1.0], atol=1e-3)
    assert 0.3 < pos[0] < 0.7
    np.testing.assert_allclose(pos, sim_tcp(env, HOME_Q)[0], rtol=0, atol=1e-9)


def test_fk_follows_the_peg_length():
    other = make_env("world.peg_length_m=0.09")
    rng = np.random.default_rng(1)
    for q in random_q(rng, 10):
        pos, rot = fk(q, 0.09)
        sim_pos, sim_rot = sim_tcp(other, q)
        np.testing.assert_allclose(pos, sim_pos, rtol=0, atol=1e-6)
        np.testing.assert_allclose(rot, sim_rot, rtol=0, atol=1e-6)
    # ... and 2 cm more peg moves the tcp 2 cm along the peg axis.
    q = HOME_Q
    (p7, r7), (p9, _) = fk(q, 0.07), fk(q, 0.09)
    np.testing.assert_allclose(p9 - p7, 0.02 * r7[:, 2], atol=1e-12)


# --- Jacobian -------------------------------------------------------------------------------


def test_jacobian_matches_central_finite_differences():
    rng = np.random.default_rng(2)
    h = 1e-6
    for q in random_q(rng, 10):
        pos, rot, jac = np.empty(3), np.empty((3, 3)), np.empty((6, 7))
        fk_jacobian_tcp(q, PEG_LENGTH_M, pos, rot, jac)
        fk_pos, fk_rot = fk(q)
        np.testing.assert_array_equal(pos, fk_pos)  # the same numbers as fk_tcp
        np.testing.assert_array_equal(rot, fk_rot)
        fd = np.empty((6, 7))
        for j in range(7):
            dq = np.zeros(7)
            dq[j] = h
            p_plus, r_plus = fk(q + dq)
            p_minus, r_minus = fk(q - dq)
            fd[:3, j] = (p_plus - p_minus) / (2 * h)
            fd[3:, j] = rot_err(r_plus, r_minus) / (2 * h)
        np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-6)


def test_jacobian_matches_mujoco_jac_site(env):
    model, data = env.physics.model.ptr, env.physics.data.ptr
    site_id = model.site(TCP).id
    rng = np.random.default_rng(3)
    for q in random_q(rng, 20):
        data.qpos[:7] = q
        mujoco.mj_forward(model, data)
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
        jac = np.empty((6, 7))
        jacobian_tcp(q, PEG_LENGTH_M, jac)
        np.testing.assert_allclose(jac[:3], jacp[:, :7], rtol=0, atol=1e-6)
        np.testing.assert_allclose(jac[3:], jacr[:, :7], rtol=0, atol=1e-6)
        np.testing.assert_allclose(PandaKinematics().jacobian(q), jac, rtol=0, atol=0)


# --- orientation error ----------------------------------------------------------------------


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, 1e-4, 0.05, 0.5, 1.2, math.pi / 2, 2.5])
def test_orientation_error_returns_the_rotation_vector(angle):
    rng = np.random.default_rng(4)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    v = angle * axis
    rot_current = rotvec_to_mat(rng.normal(size=3))  # an arbitrary current orientation
    rot_desired = rotvec_to_mat(v) @ rot_current  # rotated by v in the world frame
    err = rot_err(rot_desired, rot_current)
    # Relative accuracy for small angles (exact: no acos), absolute at large ones.
    np.testing.assert_allclose(err, v, rtol=1e-9, atol=1e-14)
    # Swapped arguments: the opposite rotation.
    np.testing.assert_allclose(rot_err(rot_current, rot_desired), -v, rtol=1e-9, atol=1e-14)


def test_orientation_error_of_equal_rotations_is_exactly_zero():
    rot = rotvec_to_mat(np.array([0.3, -1.0, 0.7]))
    assert np.all(rot_err(rot, rot) == 0.0)


# --- inverse kinematics ---------------------------------------------------------------------


def near_home_cases(n: int, seed: int):
    """(q_init, target_pos, target_rot): q near home, target within 3 cm / 0.15 rad per axis."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q0 = HOME_Q + rng.uniform(-0.1, 0.1, size=7)
        pos, rot = fk(q0)
        target_pos = pos + rng.uniform(-0.03, 0.03, size=3)
        target_rot = rotvec_to_mat(rng.uniform(-0.15, 0.15, size=3)) @ rot
        yield q0, target_pos, target_rot


def test_ik_reaches_small_offsets_in_a_few_iterations():
    kinematics = PandaKinematics(PEG_LENGTH_M)
    iters = []
    for q0, target_pos, target_rot in near_home_cases(100, seed=5):
        q = kinematics.ik(target_pos, target_rot, q0)
        iters.append(kinematics.last_ik_iters)
        pos, rot = fk(q)
        assert np.linalg.norm(pos - target_pos) < 1e-4
        assert np.linalg.norm(rot_err(target_rot, rot)) < 1e-3
        assert np.all(q >= JOINT_LOWER_RAD) and np.all(q <= JOINT_UPPER_RAD)
    assert min(iters) >= 1 and max(iters) <= 4, iters
    assert np.mean(iters) <= 3.0


def test_ik_meets_its_default_tolerances():
    q0, target_pos, target_rot = next(near_home_cases(1, seed=6))
    q = PandaKinematics().ik(target_pos, target_rot, q0)
    pos, rot = fk(q)
    assert np.linalg.norm(pos - target_pos) <= kin.IK_TOL_POS_M_DEFAULT
    assert np.linalg.norm(rot_err(target_rot, rot)) <= kin.IK_TOL_ROT_RAD_DEFAULT


def test_ik_with_zero_offset_returns_q_init_unchanged():
    rng = np.random.default_rng(7)
    for q0 in HOME_Q + rng.uniform(-0.1, 0.1, size=(10, 7)):
        pos, rot = fk(q0)
        out = np.full(7, np.nan)
        n = ik_dls(q0, pos, rot, PEG_LENGTH_M, 1e-4, 10, 1e-5, 1e-4, out)
        assert n == 0
        np.testing.assert_array_equal(out, q0)  # bit for bit
        # Even with zero tolerances: the residual of FK(q0) itself is exactly zero.
        assert ik_dls(q0, pos, rot, PEG_LENGTH_M, 1e-4, 10, 0.0, 0.0, out) == 0
        np.testing.assert_array_equal(out, q0)


def test_ik_workspace_variant_gives_the_same_answer():
    q0, target_pos, target_rot = next(near_home_cases(1, seed=8))
    a, b = np.empty(7), np.empty(7)
    work = np.full(kin.IK_WORK_SIZE, np.nan)
    na = ik_dls(q0, target_pos, target_rot, PEG_LENGTH_M, 1e-4, 10, 1e-5, 1e-4, a)
    nb = ik_dls_ws(q0, target_pos, target_rot, PEG_LENGTH_M, 1e-4, 10, 1e-5, 1e-4, work, b)
    assert na == nb > 0
    np.testing.assert_array_equal(a, b)


def test_ik_respects_the_joint_limits():
    # Elbow (joint 4, upper limit -0.0698 rad) nearly straight, target 5 cm further out:
    # reachable only by straightening the elbow past its limit.
    q0 = np.array([0.0, 0.3, 0.0, -0.15, 0.0, 1.0, math.pi / 4])
    pos, rot = fk(q0)
    direction = pos - np.array([0.0, 0.0, 0.333])  # shoulder to tcp
    target_pos = pos + 0.05 * direction / np.linalg.norm(direction)
    out = np.empty(7)
    n = ik_dls(q0, target_pos, rot, PEG_LENGTH_M, 1e-4, 20, 1e-5, 1e-4, out)
    assert n == -1
    assert np.all(out >= JOINT_LOWER_RAD) and np.all(out <= JOINT_UPPER_RAD)
    assert out[3] == JOINT_UPPER_RAD[3]  # pinned at the elbow's limit
    with pytest.raises(kin.IKNotConvergedError):
        PandaKinematics().ik(target_pos, rot, q0)
    # Joint 6 at its lower limit (-0.0175 rad), target needing it lower: clipped, in range.
    q0 = HOME_Q.copy()
    q0[5] = JOINT_LOWER_RAD[5] + 1e-3
    _, rot0 = fk(q0)
    q_beyond = q0.copy()
    q_beyond[5] -= 0.1
    target_pos, _ = fk(q_beyond)
    q = PandaKinematics().ik(target_pos, rot0, q0, strict=False)
    assert np.all(q >= JOINT_LOWER_RAD) and np.all(q <= JOINT_UPPER_RAD)


# --- figures --------------------------------------------------------------------------------


def test_kinematics_figures_are_positive_timings():
    figures = kinematics_figures()
    assert {"fk_jacobian_us", "ik_dls_us"} <= figures.keys()
    assert 0.0 < figures["fk_jacobian_us"] < math.inf
    assert 0.0 < figures["ik_dls_us"] < math.inf
    assert figures["ik_dls_iters"] >= 1


def test_ik_not_converged_is_an_rfl_error_and_a_runtime_error():
    assert issubclass(kin.IKNotConvergedError, RflError)
    assert issubclass(kin.IKNotConvergedError, RuntimeError)
