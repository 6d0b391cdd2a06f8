# @package _global_
# Fig. 5: every residual variant under the three uncertainty settings of Table I, proprio
# observation (LSTM), adaptive curriculum (hybrid_fixed: none). Paper: 40 seeds.
#   python -m rfl.run -m experiment=fig5_contact scale=paper hydra/launcher=rfl_submitit_slurm
#   python -m rfl.run -m experiment=fig5_contact scale=quick uncertainty=both   # 2-core machine
# Then: python -m rfl.collect results/sweeps/<scale>/fig5_contact && python -m rfl.plot fig5 ...
# (the sweep's end does both itself, into <sweep dir>/figures/).
defaults:
  - override /observation: proprio
experiment:
  name: fig5_contact
  figure: fig5
  sweep_subdir: ${uncertainty.name}/${variant.name}/seed${seed}
  sweep_dir: fig5_contact
  sweeps:  # by scale; seed first, so a partial sweep has every variant of the first seeds
    smoke:
      seed: range(0,2)
      uncertainty: both
      variant: hybrid,hybrid_fixed
    quick:
      seed: range(0,5)
      uncertainty: position,orientation,both
      variant: effort,wrench,joint_feedback,pose_feedback,hybrid,scratch,hybrid_fixed
    paper:
      seed: range(0,40)
      uncertainty: position,orientation,both
      variant: effort,wrench,joint_feedback,pose_feedback,hybrid,scratch,hybrid_fixed
hydra:
  sweeper:
    params:
      seed: ${experiment.sweeps.${scale.name}.seed}
      uncertainty: ${experiment.sweeps.${scale.name}.uncertainty}
      variant: ${experiment.sweeps.${scale.name}.variant}
