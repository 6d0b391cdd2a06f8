"""An exact cull of the peg-sector pairs that cannot touch, before MuJoCo's narrowphase.

The bore is 24 convex sectors (:mod:`rfl.sim.hole`). With the peg in or over the bore,
MuJoCo's broadphase passes every peg-sector pair (their bounding volumes overlap) and runs
the convex (GJK/EPA) collision of each, about 60 % of a physics step in contact, although
the peg touches two to six sectors at most. The kernel (:func:`rfl.sim.loop.run_period`)
therefore decides, before each ``mj_step1`` (whose kinematics and collision use the new
joint angles that ``mj_step2`` has just integrated), which sectors the peg certainly does
not reach, and clears the peg's bits in those sectors' ``contype``/``conaffinity`` for that
one collision pass; every bit is restored before the kernel returns.

The test is conservative (fixture frame, z up, sectors in ``z <= 0``). Sector k lies in
the half-space ``n_k . (x, y) >= R_in`` of its inner chord (unit normal ``n_k``, the chord
tangent to the bore circle of radius ``R_in``). The peg is the cylinder of centre ``c``,
unit axis ``a``, half-length ``h`` and radius ``r``; its points with ``z <= eps`` lie on the
part of the axis ``t in [lo, hi]`` with ``c_z + t a_z - r sqrt(1 - a_z^2) <= eps``. That
sub-cylinder's support in direction ``n_k``, ``n_k . c' + h' |n_k . a| + r sqrt(1 -
(n_k . a)^2)``, below ``R_in - eps`` puts every peg point either above ``z = eps`` or more than
``eps`` from the half-space: the peg is more than ``eps`` from the sector, and MuJoCo makes
a contact only below the geoms' margin (0 here). The peg's pose comes from the controller's
forward kinematics of the new joint angles (equal to MuJoCo's to ~1e-15 m), so with
``eps`` = :data:`MARGIN_M` a culled pair is one that MuJoCo's collision would have found
empty: contacts, forces and every later state stay the same bit for bit
(``tests/sim/test_sector_cull.py``), and ``mujoco.rollout`` replays of the episodes are
unchanged references.

The cull is off (:attr:`SectorCull.off_reason`) where clearing the peg's bits would also
change whether a sector collides with any other geom, where the controller's kinematics are
not the model's tcp (another robot or peg length), where the peg is not a cylinder, where
a contact margin or gap is set (the peg's, a sector's, or the options' override), and with
the environment variable ``RFL_SECTOR_CULL=0`` (to compare).
"""

from __future__ import annotations

import os
from typing import NamedTuple

import mujoco
import numba
import numpy as np

from rfl import panda_spec
from rfl.control import kinematics, rotations
from rfl.control.jit_cache import recompile_if_stale, source_crc
from rfl.control.kinematics import fk_tcp
from rfl.sim.hole import sector_vertices

ENV_SWITCH = "RFL_SECTOR_CULL"
"""Environment variable: ``0`` turns the cull off (every pair goes to MuJoCo's collision)."""

MARGIN_M = 1e-5
"""``eps``: a culled pair is more than this far apart, m (MuJoCo's convex collision resolves
distances to its ``ccd_tolerance``, 1e-8 m here; the kinematics agree to ~1e-15 m)."""

# Indices of SectorCullArrays.geometry.
G_MARGIN = 0
G_INNER_RADIUS = 1
G_PEG_RADIUS = 2
G_PEG_HALF_LENGTH = 3
G_PEG_CENTRE_TCP = 4  # (3,) the peg's centre in the tcp frame, m
G_PEG_AXIS_TCP = 7  # (3,) the peg's axis in the tcp frame
N_GEOMETRY = 10


class SectorCullArrays(NamedTuple):
    """What the kernel reads; ``geoms`` is empty when the cull is off."""

    geometry: np.ndarray  # (N_GEOMETRY,) see G_* above
    normals: np.ndarray  # (n, 2) inner-chord normals of the sectors, fixture frame
    geoms: np.ndarray  # (n,) int32 sector geom ids
    bits: np.ndarray  # (n, 4) int32: contype, conaffinity kept; contype, conaffinity culled
    geom_contype: np.ndarray  # (ngeom,) int32, a view of the model's
    geom_conaffinity: np.ndarray  # (ngeom,) int32, a view of the model's
    fixture_pos: np.ndarray  # (3,) world frame, a view of the data's xpos row, m
    fixture_xmat: np.ndarray  # (9,) fixture -> world, a view of the data's xmat row
    work_pos: np.ndarray  # (3,) scratch: the tcp position
    work_rot: np.ndarray  # (3, 3) scratch: the tcp rotation
    work_vec: np.ndarray  # (6,) scratch: the peg's centre and axis, world frame


def _pair_collides(contype_a: int, conaffinity_a: int, contype_b: int, conaffinity_b: int):
    return bool((contype_a & conaffinity_b) or (contype_b & conaffinity_a))


class SectorCull:
    """The cull's arrays for one compiled world (after composer's ``after_compile``).

    Args:
        model, data: the physics' ``MjModel`` and ``MjData``.
        peg_geom: the peg's collision geom id (a cylinder).
        tcp_site: the tcp site id (the frame of :func:`rfl.control.kinematics.fk_tcp`).
        tcp_offset_m: the tcp offset of that forward kinematics (the peg's length), m.
        fixture_body: the fixture body id (the bore's frame, :mod:`rfl.sim.hole`).
        sector_geoms: the bore sectors' geom ids, sector k at index k.
        inner_radius_m, half_width_m, depth_m: the bore's geometry (``Hole``'s arguments).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        peg_geom: int,
        tcp_site: int,
        tcp_offset_m: float,
        fixture_body: int,
        sector_geoms: list[int],
        inner_radius_m: float,
        half_width_m: float,
        depth_m: float,
    ) -> None:
        n = len(sector_geoms)
        self.off_reason = self._off_reason(model, peg_geom, sector_geoms) or _kinematics_mismatch(
            model, tcp_site, tcp_offset_m
        )
        normals = np.zeros((n, 2))
        for k in range(n):
            inner = sector_vertices(inner_radius_m, half_width_m, depth_m, n, k)[[0, 2], :2]
            mid = inner.mean(axis=0)
            normals[k] = mid / np.linalg.norm(mid)
        geometry = np.zeros(N_GEOMETRY)
        geometry[G_MARGIN] = MARGIN_M
        geometry[G_INNER_RADIUS] = inner_radius_m
        geometry[G_PEG_RADIUS], geometry[G_PEG_HALF_LENGTH] = model.geom_size[peg_geom][:2]
        centre, axis = _peg_in_tcp_frame(model, peg_geom, tcp_site)
        geometry[G_PEG_CENTRE_TCP : G_PEG_CENTRE_TCP + 3] = centre
        geometry[G_PEG_AXIS_TCP : G_PEG_AXIS_TCP + 3] = axis
        bits = np.zeros((n, 4), dtype=np.int32)
        peg_contype, peg_conaffinity = (
            model.geom_contype[peg_geom],
            model.geom_conaffinity[peg_geom],
        )
        for k, g in enumerate(sector_geoms):
            contype, conaffinity = model.geom_contype[g], model.geom_conaffinity[g]
            bits[k] = (contype, conaffinity, contype & ~peg_conaffinity, conaffinity & ~peg_contype)
        self.arrays = SectorCullArrays(
            geometry=geometry,
            normals=normals,
            geoms=np.array(sector_geoms if self.off_reason is None else [], dtype=np.int32),
            bits=bits,
            geom_contype=model.geom_contype,
            geom_conaffinity=model.geom_conaffinity,
            fixture_pos=data.xpos[fixture_body],
            fixture_xmat=data.xmat[fixture_body],
            work_pos=np.zeros(3),
            work_rot=np.zeros((3, 3)),
            work_vec=np.zeros(6),
        )

    @property
    def enabled(self) -> bool:
        return self.off_reason is None

    def switch_off(self, reason: str) -> None:
        """Every pair goes to MuJoCo's collision from the next control period on."""
        self.off_reason = reason
        self.arrays = self.arrays._replace(geoms=self.arrays.geoms[:0])

    @staticmethod
    def _off_reason(model: mujoco.MjModel, peg_geom: int, sector_geoms: list[int]) -> str | None:
        if os.environ.get(ENV_SWITCH, "1") == "0":
            return f"{ENV_SWITCH}=0"
        if model.geom_type[peg_geom] != mujoco.mjtGeom.mjGEOM_CYLINDER:
            return "the peg is not a cylinder"
        if model.geom_margin[peg_geom] > 0 or model.geom_gap[peg_geom] > 0:
            return "the peg has a contact margin or gap"
        if model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_OVERRIDE:
            return "the contact override of the model's options is on (its margin)"
        ct, ca = model.geom_contype, model.geom_conaffinity
        for s in sector_geoms:
            culled = (ct[s] & ~ca[peg_geom], ca[s] & ~ct[peg_geom])
            if model.geom_margin[s] > 0 or model.geom_gap[s] > 0:
                return "a sector has a contact margin or gap"
            if _pair_collides(ct[peg_geom], ca[peg_geom], *culled):
                return "the peg's bits cannot be cleared from a sector"
            weld = model.body_weldid[model.geom_bodyid[s]]
            for g in range(model.ngeom):
                if g == peg_geom or model.body_weldid[model.geom_bodyid[g]] == weld:
                    continue  # MuJoCo never pairs geoms of one weld group
                if _pair_collides(ct[g], ca[g], ct[s], ca[s]) != _pair_collides(
                    ct[g], ca[g], *culled
                ):
                    return "clearing the peg's bits would change another geom's pairs"
        return None


KINEMATICS_TOLERANCE = 1e-9
"""Largest difference (m, and of rotation entries) between the controller's forward kinematics
and MuJoCo's tcp site at which the cull stays on (they agree to ~1e-15)."""


def _kinematics_mismatch(model: mujoco.MjModel, tcp_site: int, tcp_offset_m: float) -> str | None:
    """None where :func:`~rfl.control.kinematics.fk_tcp` is MuJoCo's tcp site at ``qpos0`` and
    at 3 random joint offsets, else why the cull must be off."""
    scratch = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    pos, rot = np.empty(3), np.empty((3, 3))
    for k in range(4):
        scratch.qpos[:] = model.qpos0
        if k:
            scratch.qpos[:7] += rng.uniform(-0.5, 0.5, 7)
        mujoco.mj_kinematics(model, scratch)
        fk_tcp(scratch.qpos[:7].copy(), tcp_offset_m, pos, rot)
        error = max(
            np.abs(pos - scratch.site_xpos[tcp_site]).max(),
            np.abs(rot.ravel() - scratch.site_xmat[tcp_site]).max(),
        )
        if not error <= KINEMATICS_TOLERANCE:
            return f"the controller's kinematics are not the model's tcp ({error:.1e})"
    return None


def _peg_in_tcp_frame(model: mujoco.MjModel, peg_geom: int, tcp_site: int):
    """The peg's centre (3,) m and axis (3,) in the tcp frame (both on one rigid body chain)."""
    scratch = mujoco.MjData(model)
    mujoco.mj_kinematics(model, scratch)
    tcp_rot = scratch.site_xmat[tcp_site].reshape(3, 3)
    centre = tcp_rot.T @ (scratch.geom_xpos[peg_geom] - scratch.site_xpos[tcp_site])
    axis = tcp_rot.T @ scratch.geom_xmat[peg_geom].reshape(3, 3)[:, 2]
    return centre, axis / np.linalg.norm(axis)


@numba.njit(cache=True)
def cull_sectors(q, tcp_offset_m, s) -> None:
    """Clear the peg's bits of every sector that the peg at joint angles ``q`` (7,) rad
    cannot reach (module docstring); set the others' bits back."""
    g = s.geometry
    eps, r, h = g[G_MARGIN], g[G_PEG_RADIUS], g[G_PEG_HALF_LENGTH]
    pos, rot = s.work_pos, s.work_rot
    fk_tcp(q, tcp_offset_m, pos, rot)
    # The peg's centre and axis in the world frame, then in the fixture frame (R^T v).
    cw = s.work_vec[0:3]
    aw = s.work_vec[3:6]
    for i in range(3):
        cw[i] = pos[i] - s.fixture_pos[i]
        aw[i] = 0.0
        for j in range(3):
            cw[i] += rot[i, j] * g[G_PEG_CENTRE_TCP + j]
            aw[i] += rot[i, j] * g[G_PEG_AXIS_TCP + j]
    x = s.fixture_xmat
    cx = x[0] * cw[0] + x[3] * cw[1] + x[6] * cw[2]
    cy = x[1] * cw[0] + x[4] * cw[1] + x[7] * cw[2]
    cz = x[2] * cw[0] + x[5] * cw[1] + x[8] * cw[2]
    ax = x[0] * aw[0] + x[3] * aw[1] + x[6] * aw[2]
    ay = x[1] * aw[0] + x[4] * aw[1] + x[7] * aw[2]
    az = x[2] * aw[0] + x[5] * aw[1] + x[8] * aw[2]
    # The part of the axis whose cross-section reaches z <= eps.
    lo, hi = -h, h
    reach = r * np.sqrt(max(0.0, 1.0 - az * az))
    if az > 0.0:
        hi = min(hi, (eps + reach - cz) / az)
    elif az < 0.0:
        lo = max(lo, (eps + reach - cz) / az)
    elif cz - reach > eps:
        hi = lo - 1.0
    above = lo > hi  # the whole peg is above z = eps
    mid = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    limit = g[G_INNER_RADIUS] - eps
    for k in range(s.geoms.shape[0]):
        cull = above
        if not above:
            nx, ny = s.normals[k, 0], s.normals[k, 1]
            along = nx * ax + ny * ay
            support = (
                nx * (cx + mid * ax)
                + ny * (cy + mid * ay)
                + half * abs(along)
                + r * np.sqrt(max(0.0, 1.0 - along * along))
            )
            cull = support < limit
        geom = s.geoms[k]
        col = 2 if cull else 0
        s.geom_contype[geom] = s.bits[k, col]
        s.geom_conaffinity[geom] = s.bits[k, col + 1]


@numba.njit(cache=True)
def restore_sectors(s) -> None:
    """Every sector's own ``contype``/``conaffinity`` back."""
    for k in range(s.geoms.shape[0]):
        s.geom_contype[s.geoms[k]] = s.bits[k, 0]
        s.geom_conaffinity[s.geoms[k]] = s.bits[k, 1]


_CALLEES_CRC = source_crc(kinematics, rotations, panda_spec, panda_spec.PANDA_MJCF_PATH)
"""CRC-32 of the files whose jitted code and constants this file's kernels compile in."""


@numba.njit(cache=True)
def _frozen_callees_crc(out: np.ndarray) -> None:
    out[0] = _CALLEES_CRC


recompile_if_stale(
    _frozen_callees_crc,
    np.array([_CALLEES_CRC]),
    (cull_sectors, restore_sectors, _frozen_callees_crc),
)
