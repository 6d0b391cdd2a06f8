# Table I, "Only Orientation": std of the hole's tilt about horizontal axes in rad.
defaults:
  - uncertainty_schema
name: orientation
initial: {pos: 0.0, ori: 0.05}
eval: {pos: 0.0, ori: 0.15}
increment: {pos: 0.0, ori: 0.01}
