"""The peg-in-hole composer task: the Panda with the peg, the fixture at an uncertain pose.

Actions here are raw joint torques in Nm, shape (7,), held for one control step (25 physics
steps of 1 ms). The controller, state machine and residual modes build on this task.
Reward (paper §V-A): 1 when the tcp is within 5 mm of the goal point, else 0.
"""

from __future__ import annotations

import math

import numpy as np
from dm_control import composer
from omegaconf import DictConfig

from rfl.sim import contact
from rfl.sim.arena import Arena
from rfl.sim.hole import Hole
from rfl.sim.panda import Panda
from rfl.sim.peg import Peg
from rfl.sim.uncertainty import HolePose, sample_hole_pose

SUCCESS_RADIUS_M = 0.005
"""Paper §V-A: success when |p_tcp - p_goal| < 5 mm."""

HOME_Q_RAD = np.array([0.0, -0.1, 0.0, -2.2, 0.0, 2.1, np.pi / 4])
"""Initial joint configuration: peg pointing down, tip about 0.2 m above the nominal hole."""


class PegInHoleTask(composer.Task):
    """Insert the peg into the hole whose pose is sampled each episode.

    Args:
        world: the ``world`` config node (see :class:`rfl.config.WorldConfig`).
        pos_std_m: initial std of the hole's horizontal position, m.
        ori_std_rad: initial std of the hole's tilt, rad.
    """

    def __init__(self, world: DictConfig, pos_std_m: float = 0.0, ori_std_rad: float = 0.0):
        self._world = world
        nominal = np.asarray(world.hole_nominal_pos_m, float)
        self._nominal_pos = nominal
        table_top = nominal[2] - world.hole_depth_m - world.fixture_base_thickness_m
        self._arena = Arena(table_height_m=table_top, table_center_xy_m=tuple(nominal[:2]))
        self._set_options()
        self._panda = Panda()
        self._arena.attach(self._panda)
        self._peg = Peg(
            diameter_m=world.peg_diameter_m,
            length_m=world.peg_length_m,
            mass_kg=world.peg_mass_kg,
        )
        self._panda.attach(self._peg, attach_site=self._panda.flange_site)
        self._hole = Hole(
            diameter_m=world.hole_diameter_m,
            depth_m=world.hole_depth_m,
            half_width_m=world.fixture_half_width_m,
            base_thickness_m=world.fixture_base_thickness_m,
            n_sectors=world.bore_sectors,
        )
        # The hole pose is the pose of the fixture's attachment frame (a static body).
        self._hole_frame = self._arena.attach(self._hole)
        self._hole_frame.pos = nominal

        self.set_timesteps(
            control_timestep=world.control_timestep_s, physics_timestep=world.physics_timestep_s
        )
        self._pos_std_m = 0.0
        self._ori_std_rad = 0.0
        self.set_uncertainty(pos_std_m, ori_std_rad)
        self._hole_pose = HolePose(
            nominal.copy(), np.array([1.0, 0, 0, 0]), np.zeros(2), np.zeros(2)
        )

        for obs in (
            self._panda.observables.joint_positions,
            self._panda.observables.joint_velocities,
            self._panda.observables.joint_torques,
            self._peg.observables.wrist_force,
            self._peg.observables.wrist_torque,
            self._peg.observables.tcp_pos,
        ):
            obs.enabled = True

    def _set_options(self) -> None:
        option = self._arena.mjcf_model.option
        option.timestep = self._world.physics_timestep_s
        contact.configure_options(option)

    # ---- composer.Task -------------------------------------------------------------------

    @property
    def root_entity(self) -> Arena:
        return self._arena

    @property
    def panda(self) -> Panda:
        return self._panda

    @property
    def peg(self) -> Peg:
        return self._peg

    @property
    def hole(self) -> Hole:
        return self._hole

    @property
    def nominal_hole_pos_m(self) -> np.ndarray:
        """Nominal centre of the bore's upper face, world frame, shape (3,), m."""
        return self._nominal_pos.copy()

    @property
    def hole_pose(self) -> HolePose:
        """This episode's sampled (hidden) hole pose."""
        return self._hole_pose

    @property
    def uncertainty(self) -> tuple[float, float]:
        """(pos_std in m, ori_std in rad) used at the next reset."""
        return self._pos_std_m, self._ori_std_rad

    def set_uncertainty(self, pos_std_m: float, ori_std_rad: float) -> None:
        """Set the hole-pose stds used from the next reset on (e.g. by a curriculum)."""
        for name, value in (("pos_std_m", pos_std_m), ("ori_std_rad", ori_std_rad)):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self._pos_std_m = float(pos_std_m)
        self._ori_std_rad = float(ori_std_rad)

    def initialize_episode(self, physics, random_state: np.random.RandomState) -> None:
        self._hole_pose = sample_hole_pose(
            self._nominal_pos, self._pos_std_m, self._ori_std_rad, random_state
        )
        frame = physics.bind(self._hole_frame)
        frame.pos = self._hole_pose.pos_m
        frame.quat = self._hole_pose.quat
        joints = physics.bind(self._panda.joints)
        joints.qpos = HOME_Q_RAD
        joints.qvel = 0.0
        physics.bind(self._panda.actuators).ctrl = 0.0

    def before_step(self, physics, action, random_state) -> None:
        physics.bind(self._panda.actuators).ctrl = action

    def after_compile(self, physics, random_state) -> None:
        super().after_compile(physics, random_state)
        # Views of the two sites (``physics.bind`` costs ~5 us a call, at every control step).
        data = physics.data.ptr
        self._tcp_xpos = data.site_xpos[physics.bind(self._peg.tcp_site).element_id]
        self._goal_xpos = data.site_xpos[physics.bind(self._hole.goal_site).element_id]

    def tcp_to_goal_m(self, physics) -> float:
        """Distance from the tcp to the goal point, m."""
        del physics  # the views of after_compile
        offset = self._tcp_xpos - self._goal_xpos
        return math.sqrt(offset.dot(offset))  # np.linalg.norm's sqrt(x.dot(x)), bit for bit

    def get_reward(self, physics) -> float:
        return 1.0 if self.tcp_to_goal_m(physics) < SUCCESS_RADIUS_M else 0.0
