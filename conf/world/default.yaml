# The peg-in-hole world (rfl/sim). Lengths m, masses kg, times s.
defaults:
  - world_schema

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
