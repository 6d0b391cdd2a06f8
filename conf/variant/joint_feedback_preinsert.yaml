# @package _global_
# Fig. 3's joint position feedback: the residual offsets the controller's feedback in
# move_to_preinsert (the only state it acts in), so the controller itself moves the peg where
# the policy wants.
defaults:
  - override /residual: joint_feedback_preinsert   # acts in move_to_preinsert only
variant:
  name: joint_feedback_preinsert
