# @package _global_
# Fig. 5 curve: residual=scratch with the adaptive curriculum.
defaults:
  - override /residual: scratch
variant:
  name: scratch
