# @package _global_
# Fig. 5 curve: residual=pose_feedback with the adaptive curriculum.
defaults:
  - override /residual: pose_feedback
variant:
  name: pose_feedback
