# Adaptive curriculum, paper §V-C: each environment adapts the hole-pose stds on its own.
# Start and step per axis come from the uncertainty group (Table I: initial, increment).
defaults:
  - curriculum_schema
name: adaptive
window: 10        # finished episodes per decision, per env; not given for the paper's sims
                  # (its hardware run used 15); non-overlapping windows
lower: 0.6        # §V-C: window success rate < 0.6 -> one increment easier (0.6 holds)
upper: 0.7        # §V-C: window success rate > 0.7 -> one increment harder (0.7 holds)
adapt: [pos, ori] # axes that adapt; the paper's hardware run adapted only [ori]
max_pos: null     # m, cap on the position std; null = unbounded (the paper states none)
max_ori: null     # rad, cap on the tilt std; null = unbounded (the paper states none)
