"""The Franka Emika Panda as a composer Entity, from the MJCF in ``assets/panda.xml``.

Seven torque-controlled joints (``motor`` actuators, ctrl in Nm, limited to
87/87/87/87/12/12/12 Nm). Gravity compensation is done by MuJoCo (``gravcomp="1"`` on every
moving body, applied as a passive joint force), as the Franka firmware does below the
user's torque interface; commanded torques are therefore torques on top of gravity. See the
header of the MJCF for the sources of every number.
"""

from __future__ import annotations

from dm_control import composer, mjcf
from dm_control.composer.observation import observable

# The arm's numbers live in the leaf module rfl.panda_spec (shared with the controller).
from rfl.panda_spec import (
    JOINT_LOWER_RAD,
    JOINT_UPPER_RAD,
    TORQUE_LIMITS_NM,
    TORQUE_RATE_LIMIT_NM_S,
)
from rfl.panda_spec import PANDA_MJCF_PATH as ASSET_PATH

__all__ = [
    "ASSET_PATH",
    "JOINT_LOWER_RAD",
    "JOINT_UPPER_RAD",
    "TORQUE_LIMITS_NM",
    "TORQUE_RATE_LIMIT_NM_S",
    "Panda",
    "PandaObservables",
]


class Panda(composer.Entity):
    """The 7-DoF arm. Attach tools to :attr:`flange_site`."""

    def _build(self, name: str = "panda"):
        self._mjcf_root = mjcf.from_path(str(ASSET_PATH))
        self._mjcf_root.model = name
        self._joints = tuple(self._mjcf_root.find("joint", f"joint{i}") for i in range(1, 8))
        self._actuators = tuple(
            self._mjcf_root.find("actuator", f"actuator{i}") for i in range(1, 8)
        )
        self._torque_sensors = tuple(self._mjcf_root.find("sensor", f"tau{i}") for i in range(1, 8))
        self._flange = self._mjcf_root.find("site", "flange")

    def _build_observables(self):
        return PandaObservables(self)

    @property
    def mjcf_model(self):
        return self._mjcf_root

    @property
    def joints(self):
        """The seven hinge joints, base to wrist."""
        return self._joints

    @property
    def actuators(self):
        """The seven torque motors (ctrl in Nm)."""
        return self._actuators

    @property
    def torque_sensors(self):
        """The seven ``actuatorfrc`` sensors: the applied joint torques in Nm."""
        return self._torque_sensors

    @property
    def flange_site(self):
        """The flange's mounting face (Franka's F frame), where the peg attaches."""
        return self._flange


class PandaObservables(composer.Observables):
    """Joint positions (rad), velocities (rad/s) and applied torques (Nm), each shape (7,)."""

    @composer.observable
    def joint_positions(self):
        return observable.MJCFFeature("qpos", self._entity.joints)

    @composer.observable
    def joint_velocities(self):
        return observable.MJCFFeature("qvel", self._entity.joints)

    @composer.observable
    def joint_torques(self):
        return observable.MJCFFeature("sensordata", self._entity.torque_sensors)
