# @package _global_
# Fig. 5 curve: residual=wrench with the adaptive curriculum.
defaults:
  - override /residual: wrench
variant:
  name: wrench
