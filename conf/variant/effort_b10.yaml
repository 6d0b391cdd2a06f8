# @package _global_
# Fig. 3: joint effort action (RPL) with b=10 controller buffer steps (1 ms each) at the end
# of move_to_preinsert. The policy acts in move_to_preinsert only, where it must bring the
# peg over the hole it sees; the controller then has b steps to pull it back.
defaults:
  - override /residual: effort_preinsert   # acts in move_to_preinsert only
residual:
  buffer_steps: 10
variant:
  name: effort_b10
