# Uniform random actions in [-1, 1]^d, seeded from the run's seed.
defaults:
  - policy_schema
name: random
