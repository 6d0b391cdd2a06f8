# A constant action: policy.value is a scalar (every dimension) or a list of length d.
defaults:
  - policy_schema
name: constant
value: 0.0
