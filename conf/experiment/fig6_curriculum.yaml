# @package _global_
# Fig. 6: the curriculum histories (pos_std, ori_std of the training envs) of the fig5_contact
# runs. The same sweep and folder as fig5_contact: finished fig5 runs are skipped, so this
# only draws fig6 when fig5_contact has run.
defaults:
  - fig5_contact
experiment:
  name: fig6_curriculum
  figure: fig6
