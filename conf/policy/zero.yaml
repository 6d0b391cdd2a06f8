# A policy that always outputs 0: the plain controller for every residual mode but scratch.
defaults:
  - policy_schema
name: zero
