# python -m rfl.evaluate: N episodes of one configuration without learning, at the chosen
# uncertainty group's `eval` difficulty (override with uncertainty.eval.pos= / .ori=).
defaults:
  - evaluate_schema
  - world: default
  - fsm: default
  - uncertainty: both
  - controller: adaptive   # the paper's black box; impedance: the fixed law
  - curriculum: adaptive
  - residual: none
  - model: default   # the networks' sizes, where the checkpoint's run has no config.yaml
  - policy: zero
  - _self_

seed: 0

episodes: 50      # episodes to run
trace: false      # write trace.csv: one row per physics step (large: ~4000 rows an episode)
video: false      # write video.mp4 of the first episode (overview camera, 40 fps)
video_episodes: 1  # with video=true: record the first N episodes (video.mp4, video_ep1.mp4, ...)

hydra:
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d}/${now:%H-%M-%S}
  job:
    chdir: false
