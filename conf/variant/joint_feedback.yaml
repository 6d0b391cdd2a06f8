# @package _global_
# Fig. 5 curve: residual=joint_feedback with the adaptive curriculum.
defaults:
  - override /residual: joint_feedback
variant:
  name: joint_feedback
