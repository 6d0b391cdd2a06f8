# Table I, "Only Orientation": std of the hole's tilt about horizontal axes in rad.
defaults:
  - uncertainty_schema
name: orientation
initial: {pos: 0.0, ori: 0.05}    # curriculum start: pos in m, ori in rad
eval: {pos: 0.0, ori: 0.15}       # the fixed evaluation difficulty
increment: {pos: 0.0, ori: 0.01}  # curriculum step
