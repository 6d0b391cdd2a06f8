# Learning from scratch (paper §V-C baseline): in the policy's states its joint torques
# (a * scale, Nm, on top of the robot's gravity compensation) replace the controller's;
# the controller still moves, finds contact and aligns.
defaults:
  - residual_schema
name: scratch
scale: [10.0, 10.0, 10.0, 10.0, 2.0, 2.0, 2.0]
states: [search_hole, insertion]
buffer_steps: 0
