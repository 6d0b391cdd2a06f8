# Joint position feedback (RFL, paper Eq. 3): tau = f(q + a * scale, dq, tau).
# Scale in rad. At the pre-insert pose the tcp is 0.4-0.6 m from joints 1-4, so 0.05 rad
# shifts it by 2-3 cm (Table I: 1.5 cm); 0.15 rad on the wrist joints covers 0.15 rad tilts.
defaults:
  - residual_schema
name: joint_feedback
scale: [0.05, 0.05, 0.05, 0.05, 0.15, 0.15, 0.15]
states: [search_hole, insertion]
buffer_steps: 0
