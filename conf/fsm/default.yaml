# The insertion state machine (rfl/control/fsm.py; paper §III-B). Lengths m, forces N,
# times s, angles rad. It knows only the nominal hole pose.
defaults:
  - fsm_schema

preinsert_height_m: 0.02     # tip above the nominal upper face at the pre-insert pose
preinsert_tilt_rad: 0.3      # tilt of the peg about world y there (the tip leads)
approach_speed_m_s: 0.15
settle_s: 0.25
pose_tol_m: 0.003
pose_tol_rad: 0.03
contact_speed_m_s: 0.03
contact_force_n: 3.0
contact_travel_m: 0.05
search_force_n: 8.0
search_speed_m_s: 0.03
spiral_pitch_m: 0.004        # Archimedean spiral about the nominal hole centre
spiral_radius_m: 0.0125      # the pattern's bound: one peg radius
hole_detect_depth_m: 0.002   # leading point this far below the nominal upper face: found
lead_margin_m: 0.0015        # the leading point is aimed this far inside the bore's far wall
align_force_n: 8.0
align_duration_s: 0.5
align_tol_rad: 0.02
insert_force_n: 15.0
wiggle_torque_nm: 0.4        # sinusoidal torque about the tcp's x and y during insertion
wiggle_hz: 3.0
insert_goal_tol_m: 0.005
strict: false                # the paper's "strict condition"
anchor: nominal              # where find_contact and the spiral start: nominal | entry (rfl/control/fsm.py)
timeouts_s:
  move_to_preinsert: 4.0
  find_contact: 3.0
  search_hole: 5.0
  force_alignment: 2.0
  insertion: 3.0
