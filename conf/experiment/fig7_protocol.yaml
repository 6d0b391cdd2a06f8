# @package _global_
# Fig. 7: the hardware protocol in simulation. Hybrid residual; the curriculum starts at
# 5 mm and 0.015 rad and adapts only the tilt, by 0.0025 rad, over 15-episode windows;
# training only (no evaluation points while it trains), then 25 evaluation trials at
# 0.08 rad. 2 seeds. The paper reports 0.92 success on the robot.
defaults:
  - override /variant: hybrid
  - override /uncertainty: hardware
  - override /curriculum: adaptive
curriculum:
  window: 15
  adapt: [ori]
scale:
  # The paper's length: about 12 h on the robot at about 3 episodes a minute (§VI), so
  # 12 x 60 x 3 = 2160 training episodes, at every scale but smoke (experiment.sweeps).
  train_episodes: ${experiment.sweeps.${scale.name}.train_episodes}
  # One robot trained (the second one tilted the hole): one training environment, whose
  # curriculum sees every training episode, as on the robot. The 25 trials still run on
  # the evaluation environments in parallel (they are independent episodes).
  n_train_envs: 1
  eval_interval: 100000000   # more than any budget: no evaluation point while it trains
  zero_shot_episodes: 25     # the controller alone at 0.08 rad, before training
  final_eval_episodes: 25    # the 25 trials at 0.08 rad after training
experiment:
  name: fig7_protocol
  figure: fig7
  sweep_subdir: seed${seed}
  sweep_dir: fig7_protocol
  sweeps:  # the paper's 2 seeds; train_episodes feeds scale.train_episodes above
    smoke: {seed: "range(0,2)", train_episodes: "8"}
    quick: {seed: "range(0,2)", train_episodes: "2160"}
    paper: {seed: "range(0,2)", train_episodes: "2160"}
hydra:
  sweeper:
    params:
      seed: ${experiment.sweeps.${scale.name}.seed}
