# Adaptive Cartesian impedance (Johannsmeier et al. 2019, rfl/control/adaptive.py): the
# fixed law plus a feed-forward wrench and stiffness adapted online from the tracking error.
defaults:
  - impedance
  - _self_
name: adaptive
adaptive: true
