# @package _global_
# Fig. 3's joint position feedback: the residual offsets the controller's feedback from
# move_to_preinsert on, so the controller itself moves the peg where the policy wants.
defaults:
  - override /residual: joint_feedback
residual:
  states: [move_to_preinsert, search_hole, insertion]
variant:
  name: joint_feedback
