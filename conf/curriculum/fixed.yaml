# No curriculum, paper §V-C "joint space hybrid (without curriculum)": train at the constant
# difficulty the policies are evaluated at (Table I "evaluation"). lower, upper, adapt and
# max_* are not used.
defaults:
  - curriculum_schema
name: fixed
level: eval       # uncertainty row the stds stay at: eval (the paper's baseline) or initial
window: 10        # episodes per history record only (success rate over training)
