# Joint space hybrid (HRRL, paper Eq. 5): tau = f(q + a[7:] * scale[7:], dq, tau)
#                                             + a[:7] * scale[:7].
# First 7: joint torques (Nm, as residual=effort); last 7: joint-position feedback (rad, as
# residual=joint_feedback).
defaults:
  - residual_schema
name: hybrid
scale: [15.0, 15.0, 15.0, 15.0, 3.0, 3.0, 3.0, 0.05, 0.05, 0.05, 0.05, 0.15, 0.15, 0.15]
states: [search_hole, insertion]
buffer_steps: 0
