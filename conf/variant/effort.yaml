# @package _global_
# Fig. 5 curve: residual=effort with the adaptive curriculum.
defaults:
  - override /residual: effort
variant:
  name: effort
