# Fig. 3's joint effort action (RPL, paper Eq. 1), acting in move_to_preinsert only (paper
# §V-B). Scale in Nm, sized to move the tcp 3.2 cm (twice Fig. 3's 1.6 cm position std) at
# the pre-insert pose against the free-space stiffness of 1500 N/m: the torques J^T F of that
# force are 24, 10, 26, 23, 4, 9, 0 Nm (x and y taken apart); the wrist's 10 Nm stay under its
# 12 Nm limit. experiments/fig3_headroom.py checks what such an action gains.
defaults:
  - residual_schema
name: effort
scale: [30.0, 30.0, 30.0, 30.0, 10.0, 10.0, 10.0]
states: [move_to_preinsert]   # paper §V-B: the vision policy acts in this state only
buffer_steps: 0
