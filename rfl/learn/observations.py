"""The policy's observations (paper §V-B, §V-C), computed only from what a real robot reports.

The policy sees the robot's proprioception (joint angles, through the controller's own
kinematic model) and the wrist force/torque sensor; never the hidden hole pose, and never
the simulator's internal state beyond those sensors. Two kinds, both with a state vector of
:data:`STATE_DIM` = 12 float32 entries laid out as

=========  =====================================================================  ========
entries    quantity                                                               units
=========  =====================================================================  ========
0:3        tcp position, world axes, relative to a reference point (see below),   1
           divided by ``observation.pos_scale_m``, clipped to +-POS_CLIP
3:6        tcp orientation: Euler angles of ``R_tcp R_down^T``, extrinsic x-y-z    rad
6:9        contact force on the peg, tcp frame, divided by FORCE_SCALE_N          1
9:12       contact torque about the tcp point, tcp frame, / TORQUE_SCALE_NM       1
=========  =====================================================================  ========

With ``model.privileged_critic`` (off by default; not in the paper) the vector has
:data:`PRIVILEGED_DIM` more entries, 12:18, that only the critic reads
(:mod:`rfl.learn.models`): simulator facts that no robot reports, for learning only.

=========  =====================================================================  ========
12:15      the hidden hole's position (centre of the bore's upper face) minus the  1
           tcp position, world axes, / PRIVILEGED_POS_SCALE_M, clipped to +-10
15:17      the hidden hole's tilt about world x and y, / PRIVILEGED_TILT_SCALE_RAD  1
17         the episode's elapsed time over its time limit (``world.time_limit_s``)   1
=========  =====================================================================  ========

- ``proprio`` (§V-C): the position is relative to where the first contact happened
  (the state machine's ``contact_pos_m``). Before any contact it is relative to the nominal
  pre-insert position (where the state machine aims the tcp before it moves down to find
  contact; it is computed from the nominal hole pose only), so the value is small and
  informative in every state.
- ``vision`` (§V-B): the position is absolute, world frame, minus the *nominal* hole
  position (the centre of the bore's upper face that the controller knows), and a
  ``pixels`` image (84, 84, 3) uint8 RGB of the hand camera ``panda/peg/hand_camera``.

Sources and frames:

- Pose: the controller's forward kinematics of the measured joint angles ``qpos[:7]``
  (:class:`rfl.control.kinematics.PandaKinematics`), which is what a real robot reports
  and what the state machine used for ``contact_pos_m``; it matches the simulator's
  ``panda/peg/tcp`` site to numerical precision. Residual *feedback* offsets are not in it:
  the policy sees the true joint readings, not what the controller was made to believe.
- Orientation: ``R_rel = R_tcp @ R_down.T`` with ``R_down = diag(1, -1, -1)`` the nominal
  vertical, peg-down tcp orientation; Euler angles ``(a, b, c)`` with
  ``R_rel = Rz(c) Ry(b) Rx(a)`` (extrinsic rotations about the world x, then y, then z).
  They are (0, 0, 0) for the peg pointing straight down and (0, 0.3, 0) at the pre-insert
  pose (0.3 rad about the world y); continuous away from |b| = pi/2 (never reached).
- Wrench: the wrist sensor measures what the flange exerts on the peg, in the sensor
  (flange) frame, including the peg's weight. The force is tared as the state machine does
  (:meth:`~rfl.control.fsm.InsertionStateMachine.contact_force_world`:
  ``F_c = m g e_z - R_s f``), the torque likewise for the weight's moment about the sensor,
  ``tau_S = r_com x (m g e_z) - R_s t`` (``r_com``: from the sensor to the peg's centre of
  mass, half the peg length along its axis), then moved to the tcp point,
  ``tau_tcp = tau_S - (L z_tcp) x F_c``, and both rotated into the tcp frame. In free space
  both are ~0 (peg accelerations only). It is the wrench of the environment *on the peg*
  (the state machine's convention): the tcp z axis points along the peg, out of its tip, so
  pressing the peg down with 8 N reads a tcp-z force of -8 N. The values are the sensor's
  instantaneous reading at the end of the control step: contacts in the bore are
  impulsive, so single readings spike.
- Scaling: force / :data:`FORCE_SCALE_N` (20 N: the state machine presses with 8-15 N),
  torque / :data:`TORQUE_SCALE_NM` (1 Nm: the insertion wiggle is 0.4 Nm), then clipped
  to +-:data:`WRENCH_CLIP` (impacts read up to ~100 N). Non-finite values (a diverged
  state on a faulted step) are written as 0 so they cannot poison a learner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig

from rfl.control.fsm import GRAVITY_M_S2
from rfl.control.kinematics import TCP_ROT_IN_FLANGE
from rfl.errors import ConfigError

STATE_DIM = 12
"""Length of the state vector: position 3, Euler angles 3, force 3, torque 3."""

FORCE_SCALE_N = 20.0
"""The contact force is divided by this (N) so that the search/insertion forces are O(1)."""

TORQUE_SCALE_NM = 1.0
"""The contact torque about the tcp is divided by this (Nm)."""

WRENCH_CLIP = 10.0
"""Scaled wrench entries are clipped to +-this (200 N, 10 Nm)."""

POS_CLIP = 10.0
"""Scaled position entries are clipped to +-this (10 cm at ``pos_scale_m`` = 0.01 m)."""

PRIVILEGED_DIM = 6
"""Critic-only entries appended with ``model.privileged_critic``: hole minus tcp position
3, hole tilt 2, elapsed time fraction 1."""

PRIVILEGED_POS_SCALE_M = 0.01
"""The privileged hole-minus-tcp position is divided by this (m): centimetres."""

PRIVILEGED_TILT_SCALE_RAD = 0.1
"""The privileged hole tilt is divided by this (rad): Table I's tilts are O(0.1 rad)."""


def privileged_dim(cfg: DictConfig) -> int:
    """:data:`PRIVILEGED_DIM` with ``model.privileged_critic``, else 0 (also for configs
    that predate the key): the one place that reads it for the builder and the models."""
    return PRIVILEGED_DIM if bool(cfg.model.get("privileged_critic", False)) else 0


def position_scale_m(cfg: DictConfig) -> float:
    """``observation.pos_scale_m`` (m), 1.0 (metres) for configs that predate the key: the
    one place that reads it for the builder and the checkpoint policy."""
    return float(cfg.observation.get("pos_scale_m", 1.0))


KINDS = ("proprio", "vision")
"""The observation kinds: contact/proprioceptive features (§V-C), or vision (§V-B)."""

HAND_CAMERA = "panda/peg/hand_camera"
ROT_DOWN = np.diag([1.0, -1.0, -1.0])
"""Nominal tcp orientation: peg vertical, pointing down, tcp x along world x."""


@dataclass(frozen=True)
class ArraySpec:
    """Shape and dtype of one observation entry (framework-neutral)."""

    shape: tuple[int, ...]
    dtype: np.dtype
    low: float | None = None
    high: float | None = None


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors (``np.cross`` costs ~10 us a call)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def euler_xyz(rot: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z Euler angles ``(a, b, c)`` of ``rot = Rz(c) Ry(b) Rx(a)``, (3,), rad."""
    sin_b = -float(rot[2, 0])
    if abs(sin_b) <= 1.0:
        b = math.asin(sin_b)
    elif math.isnan(sin_b):  # keep NaN (min/max clamping would turn it into a bound)
        b = math.nan
    else:  # rounding errors just past +-1
        b = math.copysign(math.pi / 2, sin_b)
    a = math.atan2(float(rot[2, 1]), float(rot[2, 2]))
    c = math.atan2(float(rot[1, 0]), float(rot[0, 0]))
    return np.array([a, b, c])


class ObservationBuilder:
    """Builds the policy's observation of an :class:`~rfl.sim.insertion.InsertionEnvironment`.

    Args:
        cfg: the root config (``cfg.world`` gives the peg, the nominal hole, the camera size).
        kind: ``"proprio"`` or ``"vision"``.
        pos_scale_m: the position entries are divided by this (m); ``None`` takes
            ``cfg.observation.pos_scale_m`` (1.0, i.e. metres, where a config predates it).
        privileged: append the critic's :data:`PRIVILEGED_DIM` entries; ``None`` takes
            ``cfg.model.privileged_critic`` (false where a config predates it).

    Call :meth:`reset` after every ``env.reset()`` (composer may rebuild the physics on a
    reset; the renderer must be bound to the current one), then ``builder(env)``.

    Raises:
        ValueError: an unknown ``kind``.
    """

    def __init__(
        self,
        cfg: DictConfig,
        kind: str = "proprio",
        pos_scale_m: float | None = None,
        privileged: bool | None = None,
    ) -> None:
        if kind not in KINDS:
            raise ValueError(f"unknown observation kind '{kind}'; kinds: {', '.join(KINDS)}")
        self.kind = kind
        if pos_scale_m is None:
            pos_scale_m = position_scale_m(cfg)
        if not (math.isfinite(pos_scale_m) and pos_scale_m > 0.0):
            raise ConfigError(
                "observation.pos_scale_m", f"must be a positive finite number, got {pos_scale_m!r}"
            )
        self._pos_scale_m = float(pos_scale_m)
        self.privileged = bool(privileged_dim(cfg)) if privileged is None else bool(privileged)
        self.dim = STATE_DIM + (PRIVILEGED_DIM if self.privileged else 0)
        world = cfg.world
        self._time_limit_s = float(world.time_limit_s)
        self._nominal_hole = np.asarray(world.hole_nominal_pos_m, float)
        self._length_m = float(world.peg_length_m)
        self._weight_n = np.array([0.0, 0.0, float(world.peg_mass_kg) * GRAVITY_M_S2])
        self._camera_px = int(world.camera_size_px)
        self._renderer = None
        self._render_model = None
        self._qpos: np.ndarray | None = None
        self._force: np.ndarray | None = None
        self._torque: np.ndarray | None = None

    # ---- specs --------------------------------------------------------------------------

    @property
    def specs(self) -> dict[str, ArraySpec]:
        """Shape and dtype of each entry that :meth:`__call__` returns."""
        out = {"observation": ArraySpec((self.dim,), np.dtype(np.float32))}
        if self.kind == "vision":
            out["pixels"] = ArraySpec(
                (self._camera_px, self._camera_px, 3), np.dtype(np.uint8), 0, 255
            )
        return out

    # ---- episode ------------------------------------------------------------------------

    def reset(self, env) -> None:
        """Bind to ``env``'s current physics (after ``env.reset()``); (re)create the renderer."""
        model, data = env.physics.model.ptr, env.physics.data.ptr
        # Views into MjData (valid until the physics is rebuilt, i.e. until the next reset).
        force_adr = int(model.sensor("panda/peg/wrist_force").adr[0])
        torque_adr = int(model.sensor("panda/peg/wrist_torque").adr[0])
        self._force = data.sensordata[force_adr : force_adr + 3]
        self._torque = data.sensordata[torque_adr : torque_adr + 3]
        self._qpos = data.qpos[:7]
        if self.kind == "vision":
            model = env.physics.model.ptr
            if self._renderer is None or self._render_model is not model:
                from rfl.sim.render import CameraRenderer

                self.close()
                self._renderer = CameraRenderer(env.physics, HAND_CAMERA, self._camera_px)
                self._render_model = model

    def close(self) -> None:
        """Release the renderer's GL context (if any)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            self._render_model = None

    # ---- the observation ----------------------------------------------------------------

    def contacted(self, env) -> bool:
        """Whether the state machine has detected the first contact in this episode."""
        return env.task.contact_found

    def reference_pos(self, env) -> np.ndarray:
        """The point (3,), world frame, m, that the position entries are relative to."""
        if self.kind == "vision":
            return self._nominal_hole
        task = env.task
        if task.contact_found:
            return task.contact_pos_m
        # The nominal pre-insert position (from the nominal hole pose only).
        return task.preinsert_pos_m

    def wrench_tcp(self, rot_tcp: np.ndarray, sensor: np.ndarray) -> np.ndarray:
        """Tared contact wrench on the peg, tcp frame, about the tcp point, unscaled, (6,).

        Args:
            rot_tcp: tcp orientation (3, 3), world frame (the controller's FK).
            sensor: wrist force (N) and torque (Nm), sensor frame, (6,).
        """
        rot_sensor = rot_tcp @ TCP_ROT_IN_FLANGE.T
        axis = rot_tcp[:, 2]
        force_w = self._weight_n - rot_sensor @ sensor[:3]
        torque_s = _cross(0.5 * self._length_m * axis, self._weight_n) - rot_sensor @ sensor[3:]
        torque_tcp = torque_s - _cross(self._length_m * axis, force_w)
        out = np.empty(6)
        out[:3] = rot_tcp.T @ force_w
        out[3:] = rot_tcp.T @ torque_tcp
        return out

    def privileged_entries(self, env, tcp_pos: np.ndarray) -> np.ndarray:
        """The critic's entries (PRIVILEGED_DIM,), scaled (module docstring), float64.

        Args:
            tcp_pos: the tcp position (3,), world frame, m.
        """
        hole = env.task.hole_pose
        out = np.empty(PRIVILEGED_DIM)
        out[0:3] = np.clip((hole.pos_m - tcp_pos) / PRIVILEGED_POS_SCALE_M, -POS_CLIP, POS_CLIP)
        out[3:5] = np.clip(hole.tilt_rad / PRIVILEGED_TILT_SCALE_RAD, -POS_CLIP, POS_CLIP)
        out[5] = float(env.physics.data.time) / self._time_limit_s
        return out

    def state(self, env) -> np.ndarray:
        """The state vector (``self.dim``,) float32 (module docstring) of the bound physics."""
        if self._qpos is None:
            raise RuntimeError("ObservationBuilder.reset(env) must be called first")
        pos, rot = env.task.tcp_pose(self._qpos.copy())
        sensor = np.empty(6)
        sensor[:3] = self._force
        sensor[3:] = self._torque
        wrench = self.wrench_tcp(rot, sensor)
        wrench[:3] /= FORCE_SCALE_N
        wrench[3:] /= TORQUE_SCALE_NM
        out = np.empty(self.dim, np.float32)
        rel = (pos - self.reference_pos(env)) / self._pos_scale_m
        out[0:3] = np.clip(rel, -POS_CLIP, POS_CLIP)
        out[3:6] = euler_xyz(rot @ ROT_DOWN.T)
        out[6:12] = np.clip(wrench, -WRENCH_CLIP, WRENCH_CLIP)
        if self.privileged:
            out[STATE_DIM:] = self.privileged_entries(env, pos)
        if not np.isfinite(out).all():
            out[~np.isfinite(out)] = 0.0
        return out

    def pixels(self) -> np.ndarray:
        """A fresh copy of the hand camera's frame (H, W, 3) uint8 RGB."""
        if self._renderer is None:
            raise RuntimeError("ObservationBuilder.reset(env) must be called before rendering")
        return self._renderer.render().copy()

    def __call__(self, env) -> dict[str, np.ndarray]:
        """``{"observation": (self.dim,) float32}``, plus ``"pixels"`` (H, W, 3) uint8 for vision.

        The arrays are new (not views of reused buffers).
        """
        out = {"observation": self.state(env)}
        if self.kind == "vision":
            out["pixels"] = self.pixels()
        return out


__all__ = [
    "FORCE_SCALE_N",
    "KINDS",
    "POS_CLIP",
    "PRIVILEGED_DIM",
    "STATE_DIM",
    "TORQUE_SCALE_NM",
    "WRENCH_CLIP",
    "ArraySpec",
    "ObservationBuilder",
    "euler_xyz",
    "privileged_dim",
]
