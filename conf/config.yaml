# rfl root config. Every group and key is typed by rfl/config.py (RflConfig).
defaults:
  - rfl_schema
  - world: default
  - fsm: default
  - uncertainty: both
  - controller: impedance
  - curriculum: adaptive
  - residual: hybrid
  - observation: proprio
  - algo: ppo
  - scale: smoke
  - _self_

seed: 0   # seeds everything, once, at the start of a run

model:
  hidden: 64          # encoder width (proprio)
  lstm_hidden: 64     # the LSTM shared by actor and critic (paper Fig. 4)
  latent: 64          # vision: latent of the robot state
  vision_hidden: 256  # vision: the actor's and critic's fully connected layers
  init_log_std: -1.6  # initial action std e^-1.6 = 0.2 of the [-1, 1] action range

hydra:
  run:
    # Deterministic from the config, so relaunching the same command resumes the run.
    dir: results/runs/${scale.name}/${residual.name}-${curriculum.name}-${uncertainty.name}-${observation.name}/seed${seed}
  sweep:
    dir: results/sweeps/${scale.name}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
