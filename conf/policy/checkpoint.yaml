# A policy trained by rfl.run: policy.path=RUN_DIR (or RUN_DIR/checkpoint.pt); its mean action.
# Evaluate with the residual mode it was trained with.
defaults:
  - policy_schema
name: checkpoint
path: null
