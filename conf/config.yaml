# rfl root config. Every group and key is typed by rfl/config.py (RflConfig).
defaults:
  - rfl_schema
  - world: default
  - fsm: default
  - uncertainty: both
  - controller: impedance
  - curriculum: adaptive
  - residual: hybrid
  - _self_

seed: 0   # seeds everything, once, at the start of a run
