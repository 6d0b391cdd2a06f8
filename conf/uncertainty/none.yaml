# No uncertainty: the hole is always at its nominal pose.
defaults:
  - uncertainty_schema
name: none
initial: {pos: 0.0, ori: 0.0}
eval: {pos: 0.0, ori: 0.0}
increment: {pos: 0.0, ori: 0.0}
