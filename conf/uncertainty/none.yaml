# No uncertainty: the hole is always at its nominal pose.
defaults:
  - uncertainty_schema
name: none
initial: {pos: 0.0, ori: 0.0}    # curriculum start: pos in m, ori in rad
eval: {pos: 0.0, ori: 0.0}       # the fixed evaluation difficulty
increment: {pos: 0.0, ori: 0.0}  # curriculum step
