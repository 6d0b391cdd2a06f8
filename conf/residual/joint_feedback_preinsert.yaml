# Fig. 3's joint position feedback (RFL, paper Eq. 3), acting in move_to_preinsert only (paper
# §V-B). Scale in rad, sized to move the tcp 3.2 cm (twice Fig. 3's 1.6 cm position std) at
# the pre-insert pose: the least-norm joint offsets J^+ dx of that shift are 0.04, 0.07, 0.02,
# 0.12, 0.01, 0.05, 0.05 rad (x and y taken apart). experiments/fig3_headroom.py checks what
# such an action gains.
defaults:
  - residual_schema
name: joint_feedback
scale: [0.1, 0.1, 0.1, 0.15, 0.15, 0.15, 0.15]
states: [move_to_preinsert]   # paper §V-B: the vision policy acts in this state only
buffer_steps: 0
