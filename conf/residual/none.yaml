# The plain controller: no policy (the zero-shot baseline).
defaults:
  - residual_schema
name: none
scale: []
states: [search_hole, insertion]
buffer_steps: 0
