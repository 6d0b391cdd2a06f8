# For clusters: the paper's budget (its curves run to about 10k-20k training episodes).
defaults:
  - scale_schema
name: paper
train_episodes: 16000
eval_interval: 400
eval_episodes: 40
zero_shot_episodes: 50
final_eval_episodes: 50     # the final policy, last point of the curve
critic_warmup_episodes: 50
n_train_envs: 4
n_eval_envs: 4
episodes_per_update: 16      # training episodes per PPO update
workers: null               # episode worker processes: null = one per core this run may use
