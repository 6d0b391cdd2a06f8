"""The peg: a 25 mm x 70 mm cylinder rigidly mounted at the flange, with a wrist F/T sensor.

Frames: the peg's body frame is the flange frame (z along the peg, away from the robot).
The ``tcp`` site sits at the peg's tip, rotated -45 deg about z like Franka's default
end-effector frame (:data:`rfl.panda_spec.TCP_QUAT_IN_FLANGE`); the controller's
end-effector commands refer to it (paper §V-A).
The wrist F/T sensor (site ``ft_sensor``, at the flange face) measures the force and torque
that the flange exerts on the peg, in the site frame, in N and Nm; it includes the peg's
weight, as a real sensor does before taring.
"""

from __future__ import annotations

import math

from dm_control import composer, mjcf
from dm_control.composer.observation import observable

from rfl.panda_spec import DEFAULT_TCP_OFFSET_M, TCP_QUAT_IN_FLANGE
from rfl.sim import contact

__all__ = ["HAND_CAMERA_FOVY_DEG", "TCP_QUAT_IN_FLANGE", "Peg", "PegObservables"]

HAND_CAMERA_FOVY_DEG = 58.0


class Peg(composer.Entity):
    """The peg tool, to be attached to the Panda's flange site.

    Args:
        diameter_m: peg diameter (paper: 0.025 m).
        length_m: peg length from flange face to tip (paper: 0.070 m).
        mass_kg: peg mass.
    """

    def _build(
        self,
        diameter_m: float = 0.025,
        length_m: float = DEFAULT_TCP_OFFSET_M,
        mass_kg: float = 0.05,
    ):
        self._diameter_m = diameter_m
        self._length_m = length_m
        self._mjcf_root = mjcf.RootElement(model="peg")
        body = self._mjcf_root.worldbody.add("body", name="peg", gravcomp=1)
        radius = diameter_m / 2
        volume = math.pi * radius**2 * length_m
        self._shaft = body.add(
            "geom",
            name="peg_shaft",
            type="cylinder",
            size=[radius, length_m / 2],
            pos=[0, 0, length_m / 2],
            density=mass_kg / volume,
            contype=contact.PEG_CONTYPE,
            conaffinity=contact.PEG_CONAFFINITY,
            rgba=[0.85, 0.55, 0.15, 1],
            condim=4,
            **contact.contact_attributes(),
        )
        self._ft_site = body.add("site", name="ft_sensor", size=[0.004], rgba=[0, 0, 1, 0])
        self._tcp = body.add(
            "site",
            name="tcp",
            pos=[0, 0, length_m],
            quat=TCP_QUAT_IN_FLANGE,
            size=[0.003],
            rgba=[1, 0, 0, 1],
            group=4,
        )
        # Hand camera: beside the peg at the flange, looking along the peg past its tip.
        # MuJoCo cameras look along their -z axis; xyaxes gives the camera's x and y axes.
        cam_pos = (0.07, 0.0, 0.02)
        target = (0.0, 0.0, length_m + 0.05)
        forward = [t - c for t, c in zip(target, cam_pos, strict=True)]
        norm = math.sqrt(sum(f * f for f in forward))
        z_axis = [-f / norm for f in forward]
        x_axis = [0.0, 1.0, 0.0]
        y_axis = [
            z_axis[1] * x_axis[2] - z_axis[2] * x_axis[1],
            z_axis[2] * x_axis[0] - z_axis[0] * x_axis[2],
            z_axis[0] * x_axis[1] - z_axis[1] * x_axis[0],
        ]
        self._camera = body.add(
            "camera",
            name="hand_camera",
            pos=cam_pos,
            xyaxes=x_axis + y_axis,
            fovy=HAND_CAMERA_FOVY_DEG,
        )
        self._force = self._mjcf_root.sensor.add("force", name="wrist_force", site=self._ft_site)
        self._torque = self._mjcf_root.sensor.add("torque", name="wrist_torque", site=self._ft_site)

    def _build_observables(self):
        return PegObservables(self)

    @property
    def mjcf_model(self):
        return self._mjcf_root

    @property
    def diameter_m(self) -> float:
        return self._diameter_m

    @property
    def length_m(self) -> float:
        return self._length_m

    @property
    def shaft(self):
        """The cylinder geom ``peg_shaft``."""
        return self._shaft

    @property
    def tcp_site(self):
        """Site at the peg's tip: the tool centre point."""
        return self._tcp

    @property
    def camera(self):
        """The 84x84 hand camera (paper §V-B)."""
        return self._camera

    @property
    def force_sensor(self):
        return self._force

    @property
    def torque_sensor(self):
        return self._torque


class PegObservables(composer.Observables):
    """Wrist wrench (N, Nm, sensor frame) and tcp pose (m, world frame)."""

    @composer.observable
    def wrist_force(self):
        return observable.MJCFFeature("sensordata", self._entity.force_sensor)

    @composer.observable
    def wrist_torque(self):
        return observable.MJCFFeature("sensordata", self._entity.torque_sensor)

    @composer.observable
    def tcp_pos(self):
        return observable.MJCFFeature("xpos", self._entity.tcp_site)

    @composer.observable
    def tcp_xmat(self):
        return observable.MJCFFeature("xmat", self._entity.tcp_site)
