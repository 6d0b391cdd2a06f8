# End-effector pose feedback (paper Eq. 4): tau = f(IK(FK(q) + a * scale), dq, tau).
# a * scale = (position offset in m, rotation vector in rad), world frame at the tcp; the
# controller then believes the tcp is there and moves the real peg the other way.
# 3 cm and 0.15 rad: twice Table I's position std, its largest tilt std.
defaults:
  - residual_schema
name: pose_feedback
scale: [0.03, 0.03, 0.03, 0.15, 0.15, 0.15]
states: [search_hole, insertion]
buffer_steps: 0
