# PPO (paper: Kostrikov's pytorch PPO, no hyperparameters given). Reasons per value in
# rfl/learn/ppo.py (PPOConfig). The critic warm-up length comes from the scale group.
defaults:
  - algo_schema
name: ppo
gamma: 0.99
gae_lambda: 0.95
clip_epsilon: 0.2
entropy_coef: 0.0
value_coef: 0.5
lr: 3.0e-4
lr_schedule: constant     # or linear: lr falls to 0 over the run's training episodes
adam_eps: 1.0e-5
max_grad_norm: 0.5
epochs: 4
num_minibatches: 4
normalize_advantages: true
target_kl: null
