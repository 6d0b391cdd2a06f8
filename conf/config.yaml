# rfl root config. Every group and key is typed by rfl/config.py (RflConfig).
defaults:
  - rfl_schema
  - uncertainty: both
  - controller: impedance
  - curriculum: adaptive
  - _self_

seed: 0

world:
  peg_diameter_m: 0.025        # paper §V-A
  peg_length_m: 0.070          # paper §V-A
  peg_mass_kg: 0.05            # a 3D-printed PLA shaft
  hole_diameter_m: 0.0258      # paper §V-A: 0.4 mm radial clearance
  hole_depth_m: 0.040          # not in the paper: 40 mm keeps the flange 30 mm above the fixture
  bore_sectors: 24             # convex annular sectors that make up the bore wall
  fixture_half_width_m: 0.10   # the fixture's top plate is 0.2 m x 0.2 m
  fixture_base_thickness_m: 0.010
  hole_nominal_pos_m: [0.5, 0.0, 0.10]  # centre of the upper face, world frame
  physics_timestep_s: 0.001    # 1 kHz controller
  control_timestep_s: 0.025    # 40 Hz state machine and policy
  time_limit_s: 10.0
  camera_size_px: 84           # paper §V-B

# The insertion state machine (rfl/control/fsm.py; paper §III-B). Lengths m, forces N,
# times s, angles rad. It knows only the nominal hole pose.
fsm:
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
  search_speed_m_s: 0.02
  spiral_pitch_m: 0.004        # Archimedean spiral about the nominal hole centre
  spiral_radius_m: 0.010       # the pattern's bound
  hole_detect_depth_m: 0.002   # tip this far below the nominal upper face: hole found
  align_force_n: 8.0
  align_duration_s: 0.5
  align_tol_rad: 0.02
  insert_force_n: 15.0
  wiggle_torque_nm: 0.4        # sinusoidal torque about the tcp's x and y during insertion
  wiggle_hz: 3.0
  insert_goal_tol_m: 0.005
  strict: false                # the paper's "strict condition"
  timeouts_s:
    move_to_preinsert: 4.0
    find_contact: 3.0
    search_hole: 5.0
    force_alignment: 2.0
    insertion: 3.0
