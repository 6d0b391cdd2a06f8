# @package _global_
# Fig. 5 curve: residual=hybrid with the adaptive curriculum.
defaults:
  - override /residual: hybrid
variant:
  name: hybrid
