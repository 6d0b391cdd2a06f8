# Table I, "Only Position": std of the hole's horizontal position in m.
defaults:
  - uncertainty_schema
name: position
initial: {pos: 0.007, ori: 0.0}    # curriculum start: pos in m, ori in rad
eval: {pos: 0.016, ori: 0.0}       # the fixed evaluation difficulty
increment: {pos: 0.001, ori: 0.0}  # curriculum step
