# @package _global_
# Fig. 3: residual feedback against residual policy learning, vision observation (CNN),
# 1.6 cm position uncertainty throughout (curriculum=fixed at the position group's eval
# std, 0.016 m). Joint effort action with b = 0, 10, 100 buffer steps, the strict state
# machine, and joint position feedback. Paper: 30 seeds. The state machine goes on from where
# the peg is at the end of move_to_preinsert (fsm.anchor: entry): with the default anchor it
# re-aims at the nominal hole, and nothing the policy does there could change an episode
# (experiments/fig3_headroom.py: an oracle action gains nothing).
defaults:
  - override /observation: vision
  - override /uncertainty: position
  - override /curriculum: fixed
  - override /algo: ppo_atari     # the PPO implementation's settings for image inputs
fsm:
  anchor: entry
experiment:
  name: fig3_vision
  figure: fig3
  sweep_subdir: ${variant.name}/seed${seed}
  sweep_dir: fig3_vision
  sweeps:
    smoke:
      seed: range(0,2)
      variant: effort_b0,joint_feedback_preinsert
    quick:
      seed: range(0,5)
      variant: effort_b0,effort_b10,effort_b100,effort_strict,joint_feedback_preinsert
    paper:
      seed: range(0,30)
      variant: effort_b0,effort_b10,effort_b100,effort_strict,joint_feedback_preinsert
hydra:
  sweeper:
    params:
      seed: ${experiment.sweeps.${scale.name}.seed}
      variant: ${experiment.sweeps.${scale.name}.variant}
