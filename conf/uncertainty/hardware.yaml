# The paper's hardware protocol (§VI, Fig. 7): 5 mm position std throughout, tilt std from
# 0.015 rad up in 0.0025 rad steps (only orientation adapts), evaluated at 0.08 rad.
defaults:
  - uncertainty_schema
name: hardware
initial: {pos: 0.005, ori: 0.015}     # curriculum start: pos in m, ori in rad
eval: {pos: 0.005, ori: 0.08}         # the 25 evaluation trials
increment: {pos: 0.0, ori: 0.0025}    # curriculum step (orientation only)
