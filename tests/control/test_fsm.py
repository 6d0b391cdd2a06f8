"""The insertion state machine without the simulator: synthetic joint angles and forces.

A :class:`FakeWorld` stands in for the robot and the fixture. It "tracks" each set-point
perfectly by inverse kinematics (the FSM then reads the pose back through the same
kinematic model), except where a scenario says otherwise. Its geometry is that of the
tilted peg's *leading point* (the lowest point of the end-face rim, computed here
independently of the FSM): a surface at the nominal upper face stops the leading point
(and pushes back with a contact force; force-controlled z presses it onto the surface), a
true hole off the nominal centre lets it drop 3 mm once the spiral brings it over the hole,
and the insertion sinks it to the bottom. The wrist force handed to ``tick`` is what the
sensor would read for a contact force ``F`` on the peg: ``f = R_sensor^T ([0, 0, m g] - F)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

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


# ---- taring ---------------------------------------------------------------------------------


def test_contact_force_world_inverts_the_fake_sensor():
    fsm = make_fsm()
    world = FakeWorld()
    world.q = HOME_Q_RAD + 0.1
    world.force = np.array([1.0, -2.0, 5.0])
    _, rot = world.tip()
    np.testing.assert_allclose(fsm.contact_force_world(rot, world.wrist_force()), world.force)
    world.force = np.zeros(3)
    np.testing.assert_allclose(fsm.contact_force_world(rot, world.wrist_force()), 0, atol=1e-15)


# ---- the happy path -------------------------------------------------------------------------


@pytest.mark.parametrize("strict", [False, True])
def test_happy_path_visits_every_state_in_order(strict):
    fsm = make_fsm(strict=strict)
    r = run(fsm, FakeWorld())
    assert r.visited() == [
        State.MOVE_TO_PREINSERT,
        State.FIND_CONTACT,
        State.SEARCH_HOLE,
        State.FORCE_ALIGNMENT,
        State.INSERTION,
        State.DONE,
    ]
    assert fsm.error is None and fsm.finished
    # The pre-insert pose is checked once the motion has ended and settled, and met.
    assert r.entered_at(State.FIND_CONTACT) == pytest.approx(
        first_tick_at_or_after(preinsert_check_s(fsm))
    )
    # Contact was registered with the leading point on the surface (the tcp above it).
    rot_pre = next(
        sp.rot for s, sp in zip(r.states, r.setpoints, strict=True) if s == State.FIND_CONTACT
    )
    assert leading_point(fsm.contact_pos_m, rot_pre)[2] == pytest.approx(HOLE[2], abs=1e-4)
    assert fsm.contact_pos_m[2] > HOLE[2] + 0.5 * PEG_RADIUS_M * fsm.cfg.preinsert_tilt_rad
    # Alignment takes align_duration_s (the robot tracks the slerp).
    t_align = r.entered_at(State.FORCE_ALIGNMENT)
    assert r.entered_at(State.INSERTION) - t_align == pytest.approx(
        fsm.cfg.align_duration_s, abs=DT_S + 1e-9
    )
    # Pressing states force-control z and push down.
    for state, sp in zip(r.states, r.setpoints, strict=True):
        if sp is not None and state in (State.SEARCH_HOLE, State.FORCE_ALIGNMENT):
            assert sp.stiffness[2] == 0.0 and sp.wrench[2] < 0.0


def test_happy_path_set_points_of_the_first_two_states():
    fsm = make_fsm()
    start, _ = PandaKinematics(PEG_LENGTH_M).fk(HOME_Q_RAD)
    r = run(fsm, FakeWorld())
    moves = [
        sp for s, sp in zip(r.states, r.setpoints, strict=True) if s == State.MOVE_TO_PREINSERT
    ]
    pre = moves[-1].pos_m
    # The pre-insert pose: preinsert_height_m above the nominal face, its leading point
    # lead_margin_m inside the nominal bore's far wall.
    assert pre[2] == pytest.approx(HOLE[2] + fsm.cfg.preinsert_height_m, abs=1e-12)
    lead = leading_point(pre, moves[-1].rot)
    assert np.linalg.norm(lead[:2] - HOLE[:2]) == pytest.approx(
        HOLE_RADIUS_M - fsm.cfg.lead_margin_m, abs=2e-5
    )
    # A straight line from the start to the pre-insert pose, ending there.
    line = (pre - start) / np.linalg.norm(pre - start)
    fractions = []
    for sp in moves:
        offset = sp.pos_m - start
        np.testing.assert_allclose(np.cross(offset, line), 0.0, atol=1e-12)
        fractions.append(offset @ line / np.linalg.norm(pre - start))
    assert fractions[0] == 0.0 and np.all(np.diff(fractions) >= 0)
    # The pre-insert orientation: peg tilted by preinsert_tilt_rad about world y.
    tilt = math.acos(np.clip(-moves[-1].rot[2, 2], -1, 1))
    assert tilt == pytest.approx(fsm.cfg.preinsert_tilt_rad, abs=1e-9)
    # find_contact descends at contact_speed_m_s.
    downs = [
        (t, sp.pos_m[2])
        for t, s, sp in zip(r.times, r.states, r.setpoints, strict=True)
        if s == State.FIND_CONTACT
    ]
    (t0, z0), (t1, z1) = downs[1], downs[-1]
    assert (z0 - z1) / (t1 - t0) == pytest.approx(fsm.cfg.contact_speed_m_s, rel=1e-6)


def test_alignment_pivots_about_the_leading_point_and_insertion_presses_down():
    fsm = make_fsm()
    r = run(fsm, FakeWorld())
    rows = list(zip(r.states, r.setpoints, strict=True))
    rot_pre = next(sp.rot for s, sp in rows if s == State.SEARCH_HOLE)
    # The rim point that is lowest at the pre-insert tilt, in the tcp frame.
    ref = next(sp for s, sp in rows if s == State.SEARCH_HOLE)
    lead_in_tcp = rot_pre.T @ (leading_point(ref.pos_m, rot_pre) - ref.pos_m)
    align = [sp for s, sp in rows if s == State.FORCE_ALIGNMENT]
    pivots = np.array([sp.pos_m + sp.rot @ lead_in_tcp for sp in align])
    np.testing.assert_allclose(pivots, np.tile(pivots[0], (len(pivots), 1)), atol=2e-5)
    assert pivots[0][2] < HOLE[2] - fsm.cfg.hole_detect_depth_m  # where the hole was found
    tilts = [math.acos(np.clip(-sp.rot[2, 2], -1.0, 1.0)) for sp in align]
    assert tilts[0] > 0.5 * fsm.cfg.preinsert_tilt_rad and tilts[-1] < fsm.cfg.align_tol_rad
    assert np.all(np.diff(tilts) <= 1e-12)
    for sp in align:
        assert sp.stiffness[2] == 0.0 and sp.wrench[2] == -fsm.cfg.align_force_n
        np.testing.assert_array_equal(sp.stiffness[:2], fsm.cfg.stiffness_insert_xy)
    inserts = [sp for s, sp in rows if s == State.INSERTION]
    assert len(inserts) > 3
    for sp in inserts:
        np.testing.assert_allclose(sp.rot, np.diag([1.0, -1.0, -1.0]), atol=1e-12)
        np.testing.assert_allclose(sp.pos_m[:2], inserts[0].pos_m[:2])
        assert sp.stiffness[2] == 0.0 and sp.wrench[2] == -fsm.cfg.insert_force_n
        wiggle = np.linalg.norm(sp.wrench[3:5])
        assert wiggle == pytest.approx(fsm.cfg.wiggle_torque_nm) and sp.wrench[5] == 0.0
    # The insertion holds the xy where the alignment ended (the peg's axis over the bore).
    np.testing.assert_allclose(inserts[0].pos_m[:2], align[-1].pos_m[:2], atol=1e-4)


# ---- timeouts -------------------------------------------------------------------------------

# (state, world that stalls the skill in that state, fsm overrides so the timeout comes
# before the state's own error, the state a non-strict handover goes to or None)
STALLS = {
    "move_to_preinsert": (FakeWorld(move_after_s=math.inf), {}, State.FIND_CONTACT),
    "find_contact": (FakeWorld(surface=False), {"find_contact": 1.0}, None),
    "search_hole": (FakeWorld(hole=False), {"search_hole": 2.0}, None),
    "force_alignment": (FakeWorld(align=False), {}, State.INSERTION),
    "insertion": (FakeWorld(insert=False), {}, None),
}


@pytest.mark.parametrize("label", list(STALLS))
def test_a_stalled_state_times_out_non_strict(label):
    world_template, timeouts, handover = STALLS[label]
    world = dataclasses.replace(world_template)
    fsm = make_fsm(strict=False, timeouts_s=timeouts)
    state = State.from_label(label)
    r = run(fsm, world)
    entered = 0.0 if state == State.MOVE_TO_PREINSERT else r.entered_at(state)
    left = r.times[max(i for i, s in enumerate(r.states) if s == state) + 1]
    timeout = fsm.cfg.timeouts_s[label]
    assert left - entered == pytest.approx(timeout, abs=DT_S + 1e-9)
    if handover is None:
        assert r.states[-1] == State.RECOVERY
        assert fsm.error == f"{label}: timeout"
    else:
        # move_to_preinsert and force_alignment trust the open-loop motion and go on.
        assert r.states[r.times.index(left)] == handover
        assert State.RECOVERY not in r.states[: r.times.index(left) + 1]


@pytest.mark.parametrize("label", ["move_to_preinsert", "force_alignment"])
def test_strict_handover_states_fail_at_their_timeout(label):
    """In strict mode the two hand-over states fail at the timeout (set before the goal
    check here, which would otherwise fail first)."""
    world = dataclasses.replace(STALLS[label][0])
    fsm = make_fsm(strict=True, timeouts_s={label: 0.3 if label == "force_alignment" else 1.0})
    r = run(fsm, world)
    assert r.states[-1] == State.RECOVERY
    assert fsm.error == f"{label}: timeout"
    entered = 0.0 if label == "move_to_preinsert" else r.entered_at(State.FORCE_ALIGNMENT)
    assert r.times[-1] - entered == pytest.approx(fsm.cfg.timeouts_s[label], abs=DT_S + 1e-9)


def test_non_strict_force_alignment_hands_over_only_at_its_timeout_when_aligned_late():
    # Not aligned at align_duration_s, aligned 0.5 s later: non-strict waits and goes on.
    fsm = make_fsm(strict=False)
    world = FakeWorld(align=False)
    r0 = run(make_fsm(strict=False), FakeWorld())
    world.align_after_s = r0.entered_at(State.FORCE_ALIGNMENT) + 1.0
    r = run(fsm, world)
    assert fsm.state == State.DONE and fsm.error is None
    t_align = r.entered_at(State.FORCE_ALIGNMENT)
    t_insert = r.entered_at(State.INSERTION)
    assert (
        fsm.cfg.align_duration_s + DT_S < t_insert - t_align < fsm.cfg.timeouts_s["force_alignment"]
    )


def test_strict_force_alignment_fails_at_its_goal_check():
    fsm = make_fsm(strict=True)
    r = run(fsm, FakeWorld(align=False))
    assert fsm.state == State.RECOVERY
    assert fsm.error.startswith("force_alignment: not aligned")
    t_align = r.entered_at(State.FORCE_ALIGNMENT)
    assert r.times[-1] - t_align == pytest.approx(fsm.cfg.align_duration_s, abs=DT_S + 1e-9)


# ---- strict: the pre-insert pose -----------------------------------------------------------


def test_strict_move_to_preinsert_fails_at_the_first_check_when_the_pose_is_off():
    fsm = make_fsm(strict=True)
    r = run(fsm, FakeWorld(offset_m=(0.0, 0.005, 0.0)))
    assert fsm.state == State.RECOVERY
    assert r.visited() == [State.MOVE_TO_PREINSERT, State.RECOVERY]
    assert fsm.error.startswith("move_to_preinsert: pose not reached (5.0 mm")
    assert r.times[-1] == pytest.approx(first_tick_at_or_after(preinsert_check_s(fsm)))
    assert r.times[-1] < fsm.cfg.timeouts_s["move_to_preinsert"]


def test_strict_move_to_preinsert_accepts_an_offset_within_tolerance():
    fsm = make_fsm(strict=True)
    r = run(fsm, FakeWorld(offset_m=(0.002, 0.0, 0.0), offset_until_s=2.5))
    assert r.entered_at(State.FIND_CONTACT) == pytest.approx(
        first_tick_at_or_after(preinsert_check_s(fsm))
    )


def test_non_strict_move_to_preinsert_waits_and_succeeds_when_the_pose_is_reached_later():
    fsm = make_fsm(strict=False)
    late = preinsert_check_s(fsm) + 0.5
    assert late < fsm.cfg.timeouts_s["move_to_preinsert"] - 0.5
    r = run(fsm, FakeWorld(offset_m=(0.0, 0.005, 0.0), offset_until_s=late))
    # Still waiting (no error) until the pose is reached, then on to find_contact.
    t_contact = r.entered_at(State.FIND_CONTACT)
    assert late < t_contact <= late + 2 * DT_S
    assert State.RECOVERY not in r.states[: r.states.index(State.FIND_CONTACT)]
    assert fsm.state == State.DONE and fsm.error is None


# ---- the states' own errors ---------------------------------------------------------------


def test_find_contact_fails_after_contact_travel_without_contact():
    fsm = make_fsm()
    r = run(fsm, FakeWorld(surface=False))
    assert fsm.error == "find_contact: no contact"
    entered = r.entered_at(State.FIND_CONTACT)
    travel_s = fsm.cfg.contact_travel_m / fsm.cfg.contact_speed_m_s
    assert r.times[-1] - entered == pytest.approx(travel_s, abs=DT_S + 1e-9)
    assert r.times[-1] - entered > travel_s
    # The last set-point went down contact_travel_m (to within one tick) below pre-insert.
    pre_z = HOLE[2] + fsm.cfg.preinsert_height_m
    last = [sp for sp in r.setpoints if sp is not None][-1]
    drop = pre_z - last.pos_m[2]
    assert fsm.cfg.contact_travel_m - fsm.cfg.contact_speed_m_s * DT_S <= drop
    assert drop <= fsm.cfg.contact_travel_m


def test_contact_below_the_threshold_is_not_contact():
    fsm = make_fsm()
    world = FakeWorld(contact_force_n=fsm.cfg.contact_force_n - 0.01)
    r = run(fsm, world)
    assert State.SEARCH_HOLE not in r.states
    assert fsm.error == "find_contact: no contact"
    # ... while just above it, contact is found.
    fsm = make_fsm()
    r = run(fsm, FakeWorld(contact_force_n=fsm.cfg.contact_force_n + 0.01))
    assert State.SEARCH_HOLE in r.states


def test_search_hole_spiral_set_points_and_the_hole_not_found_error():
    fsm = make_fsm()
    r = run(fsm, FakeWorld(hole=False))
    assert fsm.error == "search_hole: hole not found"
    c = fsm.cfg
    search = [
        (t, sp)
        for t, s, sp in zip(r.times, r.states, r.setpoints, strict=True)
        if s == State.SEARCH_HOLE and sp is not None
    ]
    assert len(search) > 100
    # The spiral is centred on the pre-insert xy (the leading point's aim, see the module
    # docstring of rfl.control.fsm), which the find_contact set-points keep.
    centre = next(
        sp.pos_m[:2] for s, sp in zip(r.states, r.setpoints, strict=True) if s == State.FIND_CONTACT
    )
    assert np.linalg.norm(centre - HOLE[:2]) < c.spiral_radius_m  # the nominal hole is covered
    radii = np.array([np.linalg.norm(sp.pos_m[:2] - centre) for _, sp in search])
    assert np.all(radii <= c.spiral_radius_m + 1e-12)
    assert radii.max() > 0.95 * c.spiral_radius_m
    assert radii[0] == 0.0 and np.all(np.diff(radii) >= 0)
    for _, sp in search:
        assert sp.stiffness[2] == 0.0
        assert sp.wrench[2] == -c.search_force_n
        np.testing.assert_array_equal(sp.stiffness[:2], c.stiffness_search_xy)
        assert sp.pos_m[2] == fsm.contact_pos_m[2]
    # Archimedean: r = b theta, b = pitch / 2 pi; path speed ~ search_speed_m_s.
    xy = np.array([sp.pos_m[:2] for _, sp in search])
    speed = np.linalg.norm(np.diff(xy, axis=0), axis=1) / DT_S
    assert np.median(speed[20:]) == pytest.approx(c.search_speed_m_s, rel=0.05)
    # The error comes when the spiral's radius passes spiral_radius_m.
    b = c.spiral_pitch_m / (2 * math.pi)
    done_s = c.spiral_radius_m**2 / (2 * b) / c.search_speed_m_s
    entered = r.entered_at(State.SEARCH_HOLE)
    assert r.times[-1] - entered == pytest.approx(done_s, abs=DT_S + 1e-9)


# ---- finished -------------------------------------------------------------------------------


@pytest.mark.parametrize("world", [FakeWorld(), FakeWorld(surface=False)], ids=["done", "fail"])
def test_tick_returns_none_once_finished(world):
    fsm = make_fsm()
    r = run(fsm, dataclasses.replace(world))
    assert fsm.finished and r.setpoints[-1] is None
    state, error = fsm.state, fsm.error
    for k in range(5):
        assert fsm.tick(r.times[-1] + (k + 1) * DT_S, HOME_Q_RAD, np.zeros(3)) is None
    assert fsm.state == state and fsm.error == error
    # A reset starts the skill again.
    fsm.reset(HOME_Q_RAD, 0.0)
    assert fsm.state == State.MOVE_TO_PREINSERT and fsm.error is None
    assert fsm.tick(0.0, HOME_Q_RAD, np.zeros(3)) is not None


# ---- labels ---------------------------------------------------------------------------------


def test_state_labels_round_trip():
    for state in State:
        assert State.from_label(state.label) is state
        assert State.from_label(state.label.upper()) is state
    assert State.FIND_CONTACT.label == "find_contact"


def test_unknown_state_label_is_a_clear_value_error():
    with pytest.raises(ValueError, match=r"unknown state 'approach'.*move_to_preinsert") as info:
        State.from_label("approach")
    for state in ("find_contact", "search_hole", "force_alignment", "insertion"):
        assert state in str(info.value)
    with pytest.raises(ValueError, match="unknown state"):
        make_fsm(timeouts_s={"approach": 1.0})
