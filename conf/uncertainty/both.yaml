# Table I, "Both Unc. types": position std in m, tilt std in rad.
defaults:
  - uncertainty_schema
name: both
initial: {pos: 0.007, ori: 0.05}    # curriculum start: pos in m, ori in rad
eval: {pos: 0.015, ori: 0.1}       # the fixed evaluation difficulty
increment: {pos: 0.001, ori: 0.01}  # curriculum step
