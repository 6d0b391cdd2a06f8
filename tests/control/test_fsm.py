"""The insertion state machine without the simulator: synthetic joint angles and forces.

A :class:`~tests.control.fake_world.FakeWorld` stands in for the robot and the fixture (its
geometry and force model are described there).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rfl.control.fsm import State
from rfl.control.kinematics import PandaKinematics
from rfl.errors import ConfigError
from rfl.sim.task import HOME_Q_RAD
from tests.control.fake_world import (
    DT_S,
    HOLE,
    HOLE_RADIUS_M,
    PEG_LENGTH_M,
    PEG_RADIUS_M,
    FakeWorld,
    first_tick_at_or_after,
    leading_point,
    make_fsm,
    preinsert_check_s,
    run,
)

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


# ---- the anchor: re-aim at the nominal hole, or go on from where the peg is ----------------


def _find_contact_setpoints(r):
    return [
        sp.pos_m for s, sp in zip(r.states, r.setpoints, strict=True) if s == State.FIND_CONTACT
    ]


@pytest.mark.parametrize("anchor", ["nominal", "entry"])
def test_the_anchor_decides_where_find_contact_descends_after_an_offset_pre_insert(anchor):
    fsm = make_fsm(anchor=anchor)
    check = preinsert_check_s(fsm)
    offset = np.array([0.004, -0.006, 0.0])  # what a policy's residual might do, then stops
    r = run(fsm, FakeWorld(offset_m=tuple(offset), offset_until_s=check + 0.3))
    entered = r.entered_at(State.FIND_CONTACT)
    downs = _find_contact_setpoints(r)
    pre = fsm.preinsert_pos_m
    if anchor == "entry":  # hands over at the check, pose met or not, and descends from there
        assert entered == pytest.approx(first_tick_at_or_after(check))
        np.testing.assert_allclose(downs[0][:2], pre[:2] + offset[:2], atol=1e-6)
    else:  # waits at the nominal pose until the offset is gone, and descends along it
        assert entered > check + 0.3
        np.testing.assert_allclose(downs[0][:2], pre[:2], atol=1e-12)
    for sp in downs:
        np.testing.assert_array_equal(sp[:2], downs[0][:2])
    assert downs[-1][2] < downs[0][2]


@pytest.mark.parametrize("anchor", ["nominal", "entry"])
def test_the_anchor_decides_the_spiral_centre(anchor):
    fsm = make_fsm(anchor=anchor)
    offset = (0.005, 0.003, 0.0)
    r = run(fsm, FakeWorld(hole=False, offset_m=offset, offset_until_s=preinsert_check_s(fsm)))
    assert fsm.error == "search_hole: hole not found"
    first = next(sp for s, sp in zip(r.states, r.setpoints, strict=True) if s == State.SEARCH_HOLE)
    centre = fsm.contact_pos_m[:2] if anchor == "entry" else fsm.preinsert_pos_m[:2]
    np.testing.assert_allclose(first.pos_m[:2], centre, atol=1e-12)
    if anchor == "entry":
        assert np.linalg.norm(centre - fsm.preinsert_pos_m[:2]) > 0.004


def test_strict_entry_anchor_still_fails_an_unmet_pre_insert_goal():
    fsm = make_fsm(strict=True, anchor="entry")
    run(fsm, FakeWorld(offset_m=(0.0, 0.005, 0.0)))
    assert fsm.error.startswith("move_to_preinsert: pose not reached (5.0 mm")


def test_an_unknown_anchor_names_its_key():
    with pytest.raises(ConfigError, match=r"fsm\.anchor"):
        make_fsm(anchor="hole")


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
