# @package _global_
# Fig. 5's "joint space hybrid (without curriculum)": trained at the constant evaluation
# difficulty of the uncertainty group (Table I "evaluation").
defaults:
  - override /residual: hybrid
  - override /curriculum: fixed
variant:
  name: hybrid_fixed
