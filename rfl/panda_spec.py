"""The Franka Emika Panda's fixed numbers, shared by the simulator and the controller.

A leaf module: it imports nothing from rfl, so both :mod:`rfl.sim` (which builds the robot)
and :mod:`rfl.control` (whose black-box controller has its own model of it) read the same
values from here without depending on each other.

Limits: Franka's datasheet (joint torques 87/87/87/87/12/12/12 Nm, torque rate 1000 Nm/s,
joint ranges); its joint velocity limits (2.175 rad/s for joints 1-4, 2.61 for 5-7) are not
modelled. Arrays are (7,), base joint first.

The kinematic chain (:data:`LINK_POS_M`, :data:`LINK_QUAT`, :data:`FLANGE_OFFSET_M`) is read
from the MJCF the simulator loads, :data:`PANDA_MJCF_PATH`, when this module is imported
(:func:`chain_from_mjcf`), so the controller's model and the simulated arm cannot drift apart.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from rfl.errors import MJCFError

N_JOINTS = 7

PANDA_MJCF_PATH = Path(__file__).resolve().parent / "sim" / "assets" / "panda.xml"
"""The arm's MJCF that the simulator loads (a data file, read here without importing rfl.sim)."""

TORQUE_LIMITS_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
"""Joint torque limits (7,), Nm."""
TORQUE_RATE_LIMIT_NM_S = 1000.0
"""Joint torque rate limit, Nm/s (every joint)."""
JOINT_LOWER_RAD = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
"""Joint lower limits (7,), rad (the ``range`` of each joint in the MJCF)."""
JOINT_UPPER_RAD = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
"""Joint upper limits (7,), rad."""

DEFAULT_TCP_OFFSET_M = 0.070
"""Default flange face to tcp along the flange z: the paper's peg length, m (config
``world.peg_length_m``; the tcp is the peg's tip)."""
TCP_QUAT_IN_FLANGE = (math.cos(-math.pi / 8), 0.0, 0.0, math.sin(-math.pi / 8))
"""Rotation of the tcp frame in the flange frame: -45 deg about z (w, x, y, z), like
Franka's default end-effector frame."""


_ORIENTATION_ATTRIBUTES = ("axisangle", "euler", "xyaxes", "zaxis")
"""Body orientation attributes other than ``quat``: the chain reader rejects them."""
_ORIGIN = (0.0, 0.0, 0.0)
_NO_ROTATION = (1.0, 0.0, 0.0, 0.0)
_Z_AXIS = (0.0, 0.0, 1.0)


def _floats(element: ET.Element, name: str, default: tuple[float, ...]) -> tuple[float, ...]:
    """The attribute ``name`` of ``element`` as floats (``float`` of each token: the same
    double as the literal), or ``default`` where it is absent."""
    text = element.get(name)
    if text is None:
        return default
    values = tuple(float(token) for token in text.split())
    if len(values) != len(default):
        raise MJCFError(
            f"<{element.tag} name='{element.get('name')}'> {name}='{text}': "
            f"expected {len(default)} numbers"
        )
    return values


def _joint_axis(
    joint: ET.Element,
    body_classes: list[str],
    defaults: dict[str, ET.Element],
    parents: dict[str, str],
) -> tuple[float, ...]:
    """The joint's axis: its own, else that of its default class (its ``class``, else the
    innermost ``childclass`` of its bodies, else ``main``) or of the nearest ancestor class
    that sets one, else MuJoCo's 0 0 1."""
    if joint.get("axis") is not None:
        return _floats(joint, "axis", _Z_AXIS)
    name: str | None = joint.get("class") or (body_classes[-1] if body_classes else "main")
    while name is not None:
        default = defaults.get(name)
        for element in default.findall("joint") if default is not None else ():
            if element.get("axis") is not None:
                return _floats(element, "axis", _Z_AXIS)
        name = parents.get(name)
    return _Z_AXIS


def chain_from_mjcf(
    path: Path = PANDA_MJCF_PATH,
) -> tuple[np.ndarray, tuple[tuple[float, float, float, float], ...], float]:
    """The arm's kinematic chain as written in its MJCF.

    Walks ``link0`` -> ``link1`` ... ``link7`` -> ``flange`` and checks the form that
    :mod:`rfl.control.kinematics` assumes: ``link0`` at the origin with identity
    orientation, body ``link<i>`` carrying one hinge ``joint<i>`` at its origin about its
    local z, orientations given as ``quat`` only, and the flange offset along link 7's z
    with no rotation.

    Returns:
        ``(link_pos_m, link_quat, flange_offset_m)``: the offsets of link1..link7 in their
        parents, (7, 3) m; their orientations in their parents, 7 quaternions (w, x, y, z)
        as written (not normalised); the flange's distance along link 7's z, m.

    Raises:
        MJCFError: the file lacks one of these elements or has another form.
    """
    root = ET.parse(path).getroot()
    defaults: dict[str, ET.Element] = {}
    parents: dict[str, str] = {}

    def collect(element: ET.Element, parent: str | None) -> None:
        for child in element.findall("default"):
            name = child.get("class", "main")
            defaults[name] = child
            if parent is not None:
                parents[name] = parent
            collect(child, name)

    collect(root, None)

    def child_body(parent: ET.Element, name: str) -> ET.Element:
        body = parent.find(f"body[@name='{name}']")
        if body is None:
            raise MJCFError(f"{path}: no body '{name}' inside '{parent.get('name', parent.tag)}'")
        for attribute in _ORIENTATION_ATTRIBUTES:
            if body.get(attribute) is not None:
                raise MJCFError(f"{path}: body '{name}' sets {attribute}; write it as quat")
        return body

    body = child_body(root.find("worldbody"), "link0")
    at_origin = _floats(body, "pos", _ORIGIN) == _ORIGIN
    if not at_origin or _floats(body, "quat", _NO_ROTATION) != _NO_ROTATION:
        raise MJCFError(f"{path}: body 'link0' must sit at the origin, unrotated")
    classes = [body.get("childclass")] if body.get("childclass") else []
    positions, quats = [], []
    for i in range(1, N_JOINTS + 1):
        body = child_body(body, f"link{i}")
        if body.get("childclass"):
            classes.append(body.get("childclass"))
        joints = body.findall("joint")
        if len(joints) != 1 or joints[0].get("name") != f"joint{i}":
            raise MJCFError(f"{path}: body 'link{i}' must have exactly one joint, 'joint{i}'")
        joint = joints[0]
        if joint.get("type", "hinge") != "hinge":
            raise MJCFError(f"{path}: joint{i} must be a hinge")
        if _floats(joint, "pos", _ORIGIN) != _ORIGIN:
            raise MJCFError(f"{path}: joint{i} must sit at its body's origin")
        if _joint_axis(joint, classes, defaults, parents) != _Z_AXIS:
            raise MJCFError(f"{path}: joint{i} must turn about its body's z (axis 0 0 1)")
        positions.append(_floats(body, "pos", _ORIGIN))
        quats.append(_floats(body, "quat", _NO_ROTATION))
    flange = child_body(body, "flange")
    fx, fy, fz = _floats(flange, "pos", _ORIGIN)
    if fx != 0.0 or fy != 0.0 or _floats(flange, "quat", _NO_ROTATION) != _NO_ROTATION:
        raise MJCFError(f"{path}: body 'flange' must lie on link7's z axis, unrotated")
    return np.array(positions), tuple(quats), fz


LINK_POS_M, LINK_QUAT, FLANGE_OFFSET_M = chain_from_mjcf()
"""Offsets of link1..link7 in their parents (7, 3) m, their orientations (7 quaternions
w, x, y, z, as written in the MJCF), and the flange face along link 7's z, m. Each joint is a
hinge about its body's local z at the body's origin."""
