# For tests: the whole pipeline in well under a minute.
defaults:
  - scale_schema
name: smoke
train_episodes: 8          # training episodes in total (over the training envs)
eval_interval: 4           # an evaluation point every this many training episodes
eval_episodes: 4           # episodes per evaluation point (over the evaluation envs)
zero_shot_episodes: 4      # the controller alone, first point of the curve (paper: 50)
final_eval_episodes: 4     # the final policy, last point of the curve
critic_warmup_episodes: 4  # only the critic learns during the first ones (paper: 50)
n_train_envs: 2
n_eval_envs: 2
episodes_per_update: 2      # training episodes per PPO update
workers: 1
