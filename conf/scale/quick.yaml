# Fits a 2-core CPU: at most an hour a run (about 20 minutes measured: 0.17 s an
# episode on 2 workers, 6000 training + 24 x 20 evaluation + 50 zero-shot episodes).
defaults:
  - scale_schema
name: quick
train_episodes: 6000
eval_interval: 250
eval_episodes: 20
zero_shot_episodes: 50
final_eval_episodes: 50     # the final policy, last point of the curve
critic_warmup_episodes: 50
n_train_envs: 4
n_eval_envs: 4
episodes_per_update: 16      # training episodes per PPO update
workers: null               # episode worker processes: null = one per core this run may use
