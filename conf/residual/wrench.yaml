# End-effector wrench (paper Eq. 2): tau = f(q, dq, tau) + J(q)^T (a * scale).
# Scale in N (x, y, z) and Nm (about x, y, z), world frame at the tcp: 30 N moves the tcp
# 2 cm against 1500 N/m; 10 Nm tilts it 0.17 rad against 60 Nm/rad (Table I: 0.15 rad).
defaults:
  - residual_schema
name: wrench
scale: [30.0, 30.0, 30.0, 10.0, 10.0, 10.0]
states: [search_hole, insertion]
buffer_steps: 0
