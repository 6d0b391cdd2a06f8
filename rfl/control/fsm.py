"""The insertion state machine (paper §III-B, Fig. 2c): five states plus recovery, at 40 Hz.

It knows only the *nominal* hole pose (centre of the bore's upper face, bore axis
vertical) and reads what a real skill controller reads: the joint angles (through the
controller's kinematic model, :class:`~rfl.control.kinematics.PandaKinematics`) and the
wrist force/torque sensor. At every tick it updates the controller's set-point.

States (all positions are of the tcp, the peg's tip; world frame; z up):

1. ``move_to_preinsert``: move along a straight line at ``approach_speed_m_s`` to a pose
   ``preinsert_height_m`` above the nominal hole, the peg tilted by ``preinsert_tilt_rad``
   about the world y axis. The tilted peg's *leading point* (the lowest point of its
   end-face rim) is aimed ``lead_margin_m`` inside the far wall of the nominal bore. Goal: within
   ``pose_tol_m`` / ``pose_tol_rad`` once the motion has ended and ``settle_s`` has passed.
2. ``find_contact``: move down at ``contact_speed_m_s`` until the contact force exceeds
   ``contact_force_n``. Error: ``contact_travel_m`` travelled without contact.
3. ``search_hole``: press down with ``search_force_n`` (z is force-controlled: zero
   stiffness, feed-forward force) while the xy set-point follows an Archimedean spiral
   about the pre-insert position (see ``anchor``), pitch ``spiral_pitch_m``, radius at most
   ``spiral_radius_m``, at ``search_speed_m_s`` along the path. Goal: the leading point
   has dropped ``hole_detect_depth_m`` below the nominal upper face. Error: the spiral is
   done.
4. ``force_alignment``: keep pressing with ``align_force_n`` and rotate the peg to the
   nominal vertical over ``align_duration_s`` about the leading point (which rests
   against the bore wall), soft in xy. Goal: orientation within
   ``align_tol_rad`` of vertical.
5. ``insertion``: press down with ``insert_force_n`` plus a sinusoidal torque about the
   tcp's x and y axes (amplitude ``wiggle_torque_nm``, ``wiggle_hz``, 90 deg apart).
   Goal: the tip within ``insert_goal_tol_m`` of the nominal bottom of the bore.
6. ``recovery``: an error happened; the episode ends (the paper's reset behaviour).

``anchor`` (:data:`ANCHORS`): ``nominal`` re-aims at the nominal hole after
``move_to_preinsert``: it waits there for the goal pose (until the timeout), descends along
the nominal pre-insert xy and centres the spiral there. ``entry`` goes on from where the peg
is: ``move_to_preinsert`` hands over at its goal check whether or not the goal is met (with
``strict``, an unmet goal is an error), ``find_contact`` descends from the tcp position
measured on entering it and the spiral is centred on the first contact. Only with ``entry``
does what a policy does in ``move_to_preinsert`` (Fig. 3) carry over to the search.

Every state has a timeout (``timeouts_s``): reaching it is an error, which goes to
recovery. ``strict``: a state whose motion has ended checks its goal once and raises an
error if it is not met (the paper's "strict condition"); otherwise it keeps waiting for the
goal until its timeout, and ``move_to_preinsert`` and ``force_alignment`` then hand over
to the next state anyway (the controller trusts its open-loop motion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from rfl.checks import check_nonnegative, check_positive, check_stiffness, check_vector
from rfl.control.kinematics import PandaKinematics
from rfl.control.setpoint import SetPoint
from rfl.errors import ConfigError

GRAVITY_M_S2 = 9.81


class State(IntEnum):
    """The states; the integer is what traces and tables record."""

    MOVE_TO_PREINSERT = 0
    FIND_CONTACT = 1
    SEARCH_HOLE = 2
    FORCE_ALIGNMENT = 3
    INSERTION = 4
    RECOVERY = 5
    DONE = 6

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> State:
        try:
            return cls[label.upper()]
        except KeyError:
            names = ", ".join(s.label for s in cls if s not in (cls.RECOVERY, cls.DONE))
            raise ValueError(f"unknown state '{label}'; states are: {names}") from None


ACTIVE_STATES = tuple(s for s in State if s not in (State.RECOVERY, State.DONE))

ANCHORS = ("nominal", "entry")
"""The values of ``fsm.anchor``: whether the skill re-aims at the nominal pre-insert pose after
``move_to_preinsert`` or goes on from where the peg is (module docstring)."""


@dataclass
class FsmConfig:
    """Parameters of the state machine. Lengths in m, forces in N, times in s, angles rad.

    The schema of the ``fsm`` group (``conf/fsm/``) and what :class:`InsertionStateMachine`
    takes; ``__post_init__`` checks its ranges (stiffnesses within
    :data:`rfl.checks.MAX_STIFFNESS`), raising :class:`~rfl.errors.ConfigError`.
    """

    preinsert_height_m: float = 0.02
    preinsert_tilt_rad: float = 0.3
    approach_speed_m_s: float = 0.15
    settle_s: float = 0.25
    pose_tol_m: float = 0.003
    pose_tol_rad: float = 0.03
    contact_speed_m_s: float = 0.03
    contact_force_n: float = 3.0
    contact_travel_m: float = 0.05
    search_force_n: float = 8.0
    search_speed_m_s: float = 0.03
    spiral_pitch_m: float = 0.004
    spiral_radius_m: float = 0.0125
    hole_detect_depth_m: float = 0.002
    lead_margin_m: float = 0.0015
    align_force_n: float = 8.0
    align_duration_s: float = 0.5
    align_tol_rad: float = 0.02
    insert_force_n: float = 15.0
    wiggle_torque_nm: float = 0.4
    wiggle_hz: float = 3.0
    insert_goal_tol_m: float = 0.005
    stiffness_free: list[float] = field(default_factory=lambda: [1500.0] * 3 + [60.0] * 3)
    stiffness_search_xy: float = 1000.0
    stiffness_insert_xy: float = 200.0
    stiffness_insert_rot: float = 30.0
    timeouts_s: dict[str, float] = field(
        default_factory=lambda: {
            "move_to_preinsert": 4.0,
            "find_contact": 3.0,
            "search_hole": 5.0,
            "force_alignment": 2.0,
            "insertion": 3.0,
        }
    )
    strict: bool = False
    anchor: str = "nominal"

    def __post_init__(self) -> None:
        if self.anchor not in ANCHORS:
            raise ConfigError("fsm.anchor", f"must be one of {list(ANCHORS)}, got {self.anchor!r}")
        for key in (
            "approach_speed_m_s",
            "contact_speed_m_s",
            "contact_force_n",
            "contact_travel_m",
            "search_speed_m_s",
            "spiral_pitch_m",
            "pose_tol_m",
            "pose_tol_rad",
            "align_tol_rad",
            "insert_goal_tol_m",
            "hole_detect_depth_m",
        ):
            check_positive(f"fsm.{key}", getattr(self, key))
        for key in (
            "spiral_radius_m",
            "search_force_n",
            "align_force_n",
            "insert_force_n",
            "wiggle_torque_nm",
            "wiggle_hz",
            "settle_s",
            "align_duration_s",
            "preinsert_height_m",
        ):
            check_nonnegative(f"fsm.{key}", getattr(self, key))
        labels = {s.label for s in ACTIVE_STATES}
        for name, value in self.timeouts_s.items():
            if name not in labels:
                raise ConfigError(
                    f"fsm.timeouts_s.{name}", f"unknown state; states: {sorted(labels)}"
                )
            if not math.isfinite(value) or value <= 0:
                raise ConfigError(f"fsm.timeouts_s.{name}", f"must be > 0 s, got {value}")
        missing = labels - set(self.timeouts_s)
        if missing:
            raise ConfigError("fsm.timeouts_s", f"missing a timeout for {sorted(missing)}")
        check_vector("fsm.stiffness_free", self.stiffness_free, 6)
        check_stiffness("fsm.stiffness_free", self.stiffness_free)
        check_stiffness("fsm.stiffness_search_xy", [self.stiffness_search_xy])
        check_stiffness("fsm.stiffness_insert_xy", [self.stiffness_insert_xy])
        check_stiffness("fsm.stiffness_insert_rot", [self.stiffness_insert_rot], first_axis=3)


_HANDLERS = {
    State.MOVE_TO_PREINSERT: "_move_to_preinsert",
    State.FIND_CONTACT: "_find_contact",
    State.SEARCH_HOLE: "_search_hole",
    State.FORCE_ALIGNMENT: "_force_alignment",
    State.INSERTION: "_insertion",
}
"""The tick's method of each active state."""


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class InsertionStateMachine:
    """The skill. ``reset`` at the episode start, then ``tick`` at 40 Hz.

    Args:
        config: the parameters.
        nominal_hole_pos_m: nominal centre of the bore's upper face, world frame, (3,), m.
        hole_depth_m: nominal bore depth, m.
        kinematics: the controller's kinematic model (tcp = the peg's tip).
        tool_mass_kg: the peg's mass, to tare the wrist sensor, kg.
        flange_to_tcp_rot: rotation of the tcp frame in the sensor (flange) frame, (3, 3).
    """

    def __init__(
        self,
        config: FsmConfig,
        nominal_hole_pos_m: np.ndarray,
        hole_depth_m: float,
        kinematics: PandaKinematics,
        tool_mass_kg: float,
        flange_to_tcp_rot: np.ndarray,
        peg_radius_m: float = 0.0125,
        hole_radius_m: float = 0.0129,
    ) -> None:
        self.cfg = config
        self._hole = np.asarray(nominal_hole_pos_m, float)
        self._depth = float(hole_depth_m)
        self._kin = kinematics
        self._tool_weight = np.array([0.0, 0.0, tool_mass_kg * GRAVITY_M_S2])
        self._tcp_in_sensor = np.asarray(flange_to_tcp_rot, float)
        # Peg pointing down: tcp z along world -z; tcp x along world x.
        self._rot_down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
        self._rot_pre = _rot_y(config.preinsert_tilt_rad) @ self._rot_down
        # The tilted peg's leading point: the lowest point of its end-face rim, in the tcp
        # frame (the end face is the tcp frame's z = 0 plane), and its offset in the world.
        angles = np.linspace(0.0, 2.0 * math.pi, 360, endpoint=False)
        rim = peg_radius_m * np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], 1)
        self._lead_in_tcp = rim[np.argmin((rim @ self._rot_pre.T)[:, 2])]
        lead_offset = self._rot_pre @ self._lead_in_tcp
        lead_dir = lead_offset[:2] / max(np.linalg.norm(lead_offset[:2]), 1e-12)
        # Aim the leading point just inside the far wall of the nominal bore: rotating the
        # peg upright about it then brings the peg's axis onto the bore's axis.
        lead_target = self._hole[:2] + (hole_radius_m - config.lead_margin_m) * lead_dir
        self._search_center_xy = lead_target - lead_offset[:2]
        self._timeouts = {State.from_label(k): float(v) for k, v in config.timeouts_s.items()}
        self._stiffness_free = np.array(config.stiffness_free, float)
        self.state = State.MOVE_TO_PREINSERT
        self.error: str | None = None
        self.contact_pos_m = np.zeros(3)
        self.contact_found = False  # the first contact of this episode has been detected

    # ---- bookkeeping --------------------------------------------------------------------

    @property
    def finished(self) -> bool:
        """True once the skill has ended, in success (DONE) or error (RECOVERY)."""
        return self.state in (State.DONE, State.RECOVERY)

    @property
    def preinsert_pos_m(self) -> np.ndarray:
        """The pre-insert tcp position (3,), world frame, m (from the nominal hole only)."""
        return self._preinsert_pos.copy()

    @property
    def preinsert_rot(self) -> np.ndarray:
        """The tilted pre-insert tcp orientation (3, 3)."""
        return self._rot_pre.copy()

    @property
    def preinsert_motion_s(self) -> float:
        """Duration of this episode's motion to the pre-insert pose, s (set by ``reset``)."""
        return self._motion_s

    def preinsert_check_due(self, t_s: float) -> bool:
        """Whether the tick at ``t_s`` checks the pre-insert goal (motion over, settled)."""
        return (
            self.state == State.MOVE_TO_PREINSERT
            and t_s - self._t_enter >= self._motion_s + self.cfg.settle_s
        )

    def _enter(self, state: State, t_s: float, pos: np.ndarray, rot: np.ndarray) -> None:
        self.state = state
        self._t_enter = t_s
        self._pos_enter = pos.copy()
        self._rot_enter = rot.copy()
        self._goal_checked = False

    def _fail(self, reason: str, t_s: float, pos: np.ndarray, rot: np.ndarray) -> None:
        self.error = f"{self.state.label}: {reason}"
        self._enter(State.RECOVERY, t_s, pos, rot)

    def contact_force_world(self, rot_tcp: np.ndarray, wrist_force_n: np.ndarray) -> np.ndarray:
        """Force of the environment on the peg, world frame, (3,), N (tared for the peg).

        The sensor measures the flange's force on the peg, in the sensor (flange) frame; at
        rest it carries the peg's weight, so contact = weight - R_sensor f. ``rot_tcp`` is
        the tcp orientation (3, 3) from the controller's model.
        """
        rot_sensor = rot_tcp @ self._tcp_in_sensor.T
        return self._tool_weight - rot_sensor @ np.asarray(wrist_force_n, float)

    def reset(self, q0: np.ndarray, t_s: float = 0.0) -> None:
        """Start the skill from joint angles ``q0`` (7,) rad."""
        pos, rot = self._kin.fk(np.asarray(q0, float))
        self.error = None
        self.contact_pos_m = pos.copy()
        self.contact_found = False
        self._start_pos = pos.copy()
        self._preinsert_pos = np.array(
            [*self._search_center_xy, self._hole[2] + self.cfg.preinsert_height_m]
        )
        distance = float(np.linalg.norm(self._preinsert_pos - pos))
        self._motion_s = distance / self.cfg.approach_speed_m_s
        self._enter(State.MOVE_TO_PREINSERT, t_s, pos, rot)

    # ---- the tick -------------------------------------------------------------------------

    def tick(self, t_s: float, q: np.ndarray, wrist_force_n: np.ndarray) -> SetPoint | None:
        """Advance the skill and return the controller's new set-point (None when finished).

        Args:
            t_s: time since the episode started, s.
            q: joint angles (7,), rad, as the robot reports them (a residual feedback offset
                is not in them: it deceives the impedance law, not the skill).
            wrist_force_n: wrist sensor force (3,), sensor frame, N.
        """
        if self.finished:
            return None
        pos, rot = self._kin.fk(np.asarray(q, float))
        force = self.contact_force_world(rot, wrist_force_n)
        elapsed = t_s - self._t_enter
        timeout = self._timeouts[self.state]
        handler = getattr(self, _HANDLERS[self.state])
        state_before = self.state
        setpoint = handler(t_s, elapsed, pos, rot, force)
        if self.state == state_before and elapsed >= timeout:
            self._on_timeout(t_s, pos, rot)
            if not self.finished:
                setpoint = self._free(pos, rot)
        if self.finished:
            return None
        return setpoint

    def _on_timeout(self, t_s: float, pos: np.ndarray, rot: np.ndarray) -> None:
        handover = {
            State.MOVE_TO_PREINSERT: State.FIND_CONTACT,
            State.FORCE_ALIGNMENT: State.INSERTION,
        }
        if self.state in handover and not self.cfg.strict:
            if self.state == State.FORCE_ALIGNMENT:
                self._insert_xy = self._align_setpoint(self.cfg.align_duration_s).pos_m[:2]
            self._enter(handover[self.state], t_s, pos, rot)
        else:
            self._fail("timeout", t_s, pos, rot)

    def _free(self, pos: np.ndarray, rot: np.ndarray) -> SetPoint:
        return SetPoint(pos_m=pos, rot=rot, stiffness=self._stiffness_free.copy())

    def _pose_error(self, pos, rot, pos_d, rot_d) -> tuple[float, float]:
        rel = rot_d @ rot.T
        angle = math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1.0) / 2.0)))
        return float(np.linalg.norm(pos - pos_d)), angle

    def _move_to_preinsert(self, t_s, elapsed, pos, rot, force) -> SetPoint:
        c = self.cfg
        frac = min(1.0, elapsed / self._motion_s) if self._motion_s > 0 else 1.0
        smooth = frac * frac * (3.0 - 2.0 * frac)  # smoothstep: zero velocity at both ends
        target = self._start_pos + smooth * (self._preinsert_pos - self._start_pos)
        # Orientation: slerp from the start orientation to the tilted pre-insert one.
        rot_target = _slerp(self._rot_enter, self._rot_pre, smooth)
        if elapsed >= self._motion_s + c.settle_s:
            err_pos, err_rot = self._pose_error(pos, rot, self._preinsert_pos, self._rot_pre)
            reached = err_pos < c.pose_tol_m and err_rot < c.pose_tol_rad
            if c.strict and not reached:
                self._fail(
                    f"pose not reached ({err_pos * 1e3:.1f} mm, {err_rot:.3f} rad)", t_s, pos, rot
                )
            elif reached or c.anchor == "entry":  # entry: go on from where the peg is
                self._enter(State.FIND_CONTACT, t_s, pos, rot)
                return self._free(self._descent_start(), self._rot_pre)
        return self._free(target, rot_target)

    def _find_contact(self, t_s, elapsed, pos, rot, force) -> SetPoint:
        c = self.cfg
        if force[2] > c.contact_force_n:
            self.contact_pos_m = pos.copy()
            self.contact_found = True
            self._enter(State.SEARCH_HOLE, t_s, pos, rot)
            return self._search_setpoint(0.0)
        travel = c.contact_speed_m_s * elapsed
        if travel > c.contact_travel_m:
            self._fail("no contact", t_s, pos, rot)
        target = self._descent_start() - np.array([0.0, 0.0, travel])
        return self._free(target, self._rot_pre)

    def _descent_start(self) -> np.ndarray:
        """Where ``find_contact`` moves down from (3,), world frame, m (``fsm.anchor``)."""
        return self._pos_enter if self.cfg.anchor == "entry" else self._preinsert_pos

    def _spiral_center_xy(self) -> np.ndarray:
        """The search spiral's centre (2,), world frame, m (``fsm.anchor``)."""
        return self.contact_pos_m[:2] if self.cfg.anchor == "entry" else self._search_center_xy

    def _spiral_xy(self, elapsed: float) -> tuple[np.ndarray, bool]:
        """Archimedean spiral r = b theta, b = pitch / 2 pi, at constant path speed."""
        c = self.cfg
        b = c.spiral_pitch_m / (2.0 * math.pi)
        path = c.search_speed_m_s * elapsed
        theta = math.sqrt(2.0 * path / b) if path > 0 else 0.0  # arc length ~ b theta^2 / 2
        radius = b * theta
        done = radius > c.spiral_radius_m
        radius = min(radius, c.spiral_radius_m)
        offset = radius * np.array([math.cos(theta), math.sin(theta)])
        return self._spiral_center_xy() + offset, done

    def _search_setpoint(self, elapsed: float) -> SetPoint:
        c = self.cfg
        xy, _ = self._spiral_xy(elapsed)
        stiffness = self._stiffness_free.copy()
        stiffness[0:2] = c.stiffness_search_xy
        stiffness[2] = 0.0
        wrench = np.array([0.0, 0.0, -c.search_force_n, 0.0, 0.0, 0.0])
        pos = np.array([xy[0], xy[1], self.contact_pos_m[2]])
        return SetPoint(pos_m=pos, rot=self._rot_pre, stiffness=stiffness, wrench=wrench)

    def leading_point(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """World position (3,) of the peg's leading point for the tcp pose (pos, rot), m."""
        return pos + rot @ self._lead_in_tcp

    def _search_hole(self, t_s, elapsed, pos, rot, force) -> SetPoint:
        c = self.cfg
        if self.leading_point(pos, rot)[2] < self._hole[2] - c.hole_detect_depth_m:
            self._enter(State.FORCE_ALIGNMENT, t_s, pos, rot)
            self._pivot = self.leading_point(pos, rot)
            return self._align_setpoint(0.0)
        _, done = self._spiral_xy(elapsed)
        if done:
            self._fail("hole not found", t_s, pos, rot)
        return self._search_setpoint(elapsed)

    def _align_setpoint(self, elapsed: float) -> SetPoint:
        c = self.cfg
        frac = min(1.0, elapsed / c.align_duration_s) if c.align_duration_s > 0 else 1.0
        rot_target = _slerp(self._rot_enter, self._rot_down, frac * frac * (3.0 - 2.0 * frac))
        stiffness = self._stiffness_free.copy()
        stiffness[0:2] = c.stiffness_insert_xy
        stiffness[2] = 0.0
        wrench = np.array([0.0, 0.0, -c.align_force_n, 0.0, 0.0, 0.0])
        # Rotate about the leading point, which rests against the bore's far wall.
        pos = self._pivot - rot_target @ self._lead_in_tcp
        return SetPoint(pos_m=pos, rot=rot_target, stiffness=stiffness, wrench=wrench)

    def _force_alignment(self, t_s, elapsed, pos, rot, force) -> SetPoint:
        c = self.cfg
        if elapsed >= c.align_duration_s:
            _, err_rot = self._pose_error(pos, rot, pos, self._rot_down)
            if err_rot < c.align_tol_rad:
                self._enter(State.INSERTION, t_s, pos, rot)
                self._insert_xy = self._align_setpoint(c.align_duration_s).pos_m[:2]
                return self._insert_setpoint(0.0)
            if c.strict and not self._goal_checked:
                self._fail(f"not aligned ({err_rot:.3f} rad)", t_s, pos, rot)
            self._goal_checked = True
        return self._align_setpoint(elapsed)

    def _insert_setpoint(self, elapsed: float) -> SetPoint:
        c = self.cfg
        stiffness = self._stiffness_free.copy()
        stiffness[0:2] = c.stiffness_insert_xy
        stiffness[2] = 0.0
        stiffness[3:6] = c.stiffness_insert_rot
        phase = 2.0 * math.pi * c.wiggle_hz * elapsed
        wiggle_tcp = c.wiggle_torque_nm * np.array([math.sin(phase), math.cos(phase), 0.0])
        wiggle_world = self._rot_down @ wiggle_tcp
        wrench = np.concatenate([[0.0, 0.0, -c.insert_force_n], wiggle_world])
        pos = np.array([*self._insert_xy, self._pos_enter[2]])
        return SetPoint(pos_m=pos, rot=self._rot_down, stiffness=stiffness, wrench=wrench)

    def _insertion(self, t_s, elapsed, pos, rot, force) -> SetPoint:
        c = self.cfg
        bottom = self._hole - np.array([0.0, 0.0, self._depth])
        if pos[2] < bottom[2] + c.insert_goal_tol_m:
            self._enter(State.DONE, t_s, pos, rot)
        return self._insert_setpoint(elapsed)


def _slerp(rot_a: np.ndarray, rot_b: np.ndarray, frac: float) -> np.ndarray:
    """Rotation a fraction ``frac`` of the way from ``rot_a`` to ``rot_b`` (3, 3 each)."""
    rel = rot_b @ rot_a.T
    angle = math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1.0) / 2.0)))
    if angle < 1e-9:
        return rot_b.copy()
    axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    axis /= 2.0 * math.sin(angle)
    a = frac * angle
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    step = np.eye(3) + math.sin(a) * k + (1.0 - math.cos(a)) * (k @ k)
    return step @ rot_a
