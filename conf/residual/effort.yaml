# Joint effort action (RPL, paper Eq. 1): tau = f(q, dq, tau) + a * scale.
# Scale in Nm. Moving the tcp 1.5 cm (Table I's eval std) against the controller's 1500 N/m
# takes 22.5 N, about 10 Nm at the shoulder and elbow joints at the pre-insert pose; 15 Nm
# leaves headroom. Wrist joints: 3 Nm (a quarter of their 12 Nm limit).
defaults:
  - residual_schema
name: effort
scale: [15.0, 15.0, 15.0, 15.0, 3.0, 3.0, 3.0]
states: [search_hole, insertion]
buffer_steps: 0
