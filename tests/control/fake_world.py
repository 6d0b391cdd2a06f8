"""A stand-in for the robot and the fixture as the insertion state machine sees them.

:class:`FakeWorld` "tracks" each set-point perfectly by inverse kinematics (the FSM then
reads the pose back through the same kinematic model), except where a scenario says
otherwise. Its geometry is that of the tilted peg's *leading point* (the lowest point of
the end-face rim, computed here independently of the FSM): a surface at the nominal upper
face stops the leading point (and pushes back with a contact force; force-controlled z
presses it onto the surface), a true hole off the nominal centre lets it drop 3 mm once the
spiral brings it over the hole, and the insertion sinks it to the bottom. The wrist force
handed to ``tick`` is what the sensor would read for a contact force ``F`` on the peg:
``f = R_sensor^T ([0, 0, m g] - F)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from rfl.control.fsm import GRAVITY_M_S2, FsmConfig, InsertionStateMachine, State
from rfl.control.kinematics import TCP_ROT_IN_FLANGE, PandaKinematics
from rfl.sim.task import HOME_Q_RAD

HOLE = np.array([0.5, 0.0, 0.1])
DEPTH_M = 0.04
PEG_LENGTH_M = 0.07
TOOL_MASS_KG = 0.05
DT_S = 0.025  # 40 Hz
PEG_RADIUS_M = 0.0125
HOLE_RADIUS_M = 0.0129
# The true hole, off the nominal centre away from the leading point (which the pre-insert
# pose puts just inside the nominal bore's far wall, on the +x side for a tilt about y), so
# the leading point first lands on the surface.
TRUE_HOLE_XY = HOLE[:2] + np.array([-0.005, 0.002])
CAPTURE_MARGIN_M = 0.001  # the leading point drops once this far inside the true bore


def leading_point(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Lowest point of the peg's end-face rim (the tcp frame's z = 0 circle), world, m."""
    down = -rot[2, :2]  # rim direction (tcp x, y) that lowers z most
    norm = np.linalg.norm(down)
    if norm < 1e-12:
        return np.array(pos, float)
    u = down / norm
    return pos + PEG_RADIUS_M * (u[0] * rot[:, 0] + u[1] * rot[:, 1])


def make_fsm(strict: bool = False, **overrides) -> InsertionStateMachine:
    timeouts = FsmConfig().timeouts_s | overrides.pop("timeouts_s", {})
    cfg = FsmConfig(strict=strict, timeouts_s=timeouts, **overrides)
    fsm = InsertionStateMachine(
        cfg,
        nominal_hole_pos_m=HOLE,
        hole_depth_m=DEPTH_M,
        kinematics=PandaKinematics(PEG_LENGTH_M),
        tool_mass_kg=TOOL_MASS_KG,
        flange_to_tcp_rot=TCP_ROT_IN_FLANGE,
        peg_radius_m=PEG_RADIUS_M,
        hole_radius_m=HOLE_RADIUS_M,
    )
    fsm.reset(HOME_Q_RAD, 0.0)
    return fsm


@dataclasses.dataclass
class FakeWorld:
    """The robot and the fixture, as far as the FSM can see them.

    Attributes:
        surface: a fixture face at the nominal height (else free space below).
        hole: the true hole exists (at TRUE_HOLE_XY), else the surface is unbroken.
        move_after_s: the robot stays at HOME until then (it cannot reach the pre-insert).
        offset_m: a constant tcp position offset from every set-point until offset_until_s.
        align: the robot follows orientation set-points while pressing; else it stays
            tilted from search_hole on (the alignment never happens), until align_after_s.
        insert: the peg sinks 2 mm per tick during insertion (else it jams).
        contact_force_n: the upward force of the fixture on the tip while they touch.
    """

    surface: bool = True
    hole: bool = True
    move_after_s: float = 0.0
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset_until_s: float = math.inf
    align: bool = True
    align_after_s: float = math.inf
    insert: bool = True
    contact_force_n: float = 6.0

    def __post_init__(self) -> None:
        self.kin = PandaKinematics(PEG_LENGTH_M)
        self.q = HOME_Q_RAD.copy()
        self.in_hole = False
        self.sunk_m = 0.0
        self.force = np.zeros(3)
        self.stuck_rot: np.ndarray | None = None

    def wrist_force(self) -> np.ndarray:
        """Sensor reading (flange frame) for the current contact force on the peg."""
        _, rot = self.kin.fk(self.q)
        rot_sensor = rot @ TCP_ROT_IN_FLANGE.T
        weight = np.array([0.0, 0.0, TOOL_MASS_KG * GRAVITY_M_S2])
        return rot_sensor.T @ (weight - self.force)

    def tip(self) -> tuple[np.ndarray, np.ndarray]:
        return self.kin.fk(self.q)

    def go(self, pos: np.ndarray, rot: np.ndarray) -> None:
        self.q = self.kin.ik(pos, rot, self.q, max_iters=100)

    def update(self, t_s: float, state: State, sp) -> None:
        """Respond to the set-point ``sp`` just issued in ``state`` (the next tick sees it)."""
        if t_s < self.move_after_s:
            return
        pos = np.array(sp.pos_m, float)
        rot = np.array(sp.rot, float)
        if t_s < self.offset_until_s:
            pos = pos + np.asarray(self.offset_m)
        if state >= State.SEARCH_HOLE and not (self.align or t_s >= self.align_after_s):
            if self.stuck_rot is None:
                self.stuck_rot = self.tip()[1]
            rot = self.stuck_rot
        lead = leading_point(pos, rot)
        surface_z = HOLE[2]
        pressing = sp.stiffness[2] == 0.0  # force-controlled z: pressed onto the support
        if (
            self.hole
            and (pressing or lead[2] <= surface_z)
            and np.linalg.norm(lead[:2] - TRUE_HOLE_XY) < HOLE_RADIUS_M - CAPTURE_MARGIN_M
        ):
            self.in_hole = True
        floor = -math.inf
        if self.in_hole:
            if state == State.INSERTION and self.insert:
                self.sunk_m += 0.002
            floor = max(surface_z - 0.003 - self.sunk_m, HOLE[2] - DEPTH_M)
        elif self.surface:
            floor = surface_z
        self.force = np.zeros(3)
        if lead[2] < floor or (pressing and math.isfinite(floor)):
            pos[2] += floor - lead[2]
            self.force = np.array([0.0, 0.0, self.contact_force_n])
        self.go(pos, rot)


@dataclasses.dataclass
class Run:
    times: list[float]
    states: list[State]  # the state *after* each tick
    setpoints: list  # the set-point returned by each tick (None once finished)

    def visited(self) -> list[State]:
        out = [State.MOVE_TO_PREINSERT]
        for s in self.states:
            if s != out[-1]:
                out.append(s)
        return out

    def entered_at(self, state: State) -> float:
        """Time of the first tick that ended in ``state``."""
        return self.times[self.states.index(state)]


def run(fsm: InsertionStateMachine, world: FakeWorld, t_end_s: float = 20.0) -> Run:
    times, states, setpoints = [], [], []
    k = 0
    while True:
        t = k * DT_S
        k += 1
        sp = fsm.tick(t, world.q.copy(), world.wrist_force())
        times.append(t)
        states.append(fsm.state)
        setpoints.append(sp)
        if sp is None or t >= t_end_s:
            return Run(times, states, setpoints)
        world.update(t, fsm.state, sp)


def preinsert_pos(fsm: InsertionStateMachine) -> np.ndarray:
    """The pre-insert position: the motion's end set-point (a throw-away FSM ticked late)."""
    probe = make_fsm(strict=False, settle_s=fsm.cfg.settle_s)
    late = 0.9 * probe.cfg.timeouts_s["move_to_preinsert"]
    return probe.tick(late, HOME_Q_RAD, FakeWorld().wrist_force()).pos_m


def preinsert_check_s(fsm: InsertionStateMachine) -> float:
    """When the pre-insert goal is first checked: straight-line motion end + settle_s."""
    start, _ = PandaKinematics(PEG_LENGTH_M).fk(HOME_Q_RAD)
    distance = np.linalg.norm(preinsert_pos(fsm) - start)
    return distance / fsm.cfg.approach_speed_m_s + fsm.cfg.settle_s


def first_tick_at_or_after(t_s: float) -> float:
    return math.ceil(t_s / DT_S - 1e-9) * DT_S
