# @package _global_
# Fig. 3's "strict condition": joint effort action (b=0), and the state machine ends the
# episode with an error when move_to_preinsert does not reach its goal pose (fsm.strict).
defaults:
  - override /residual: effort_preinsert   # acts in move_to_preinsert only
residual:
  buffer_steps: 0
fsm:
  strict: true
variant:
  name: effort_strict
