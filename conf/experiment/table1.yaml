# @package _global_
# Table I: the curriculum parameters of conf/uncertainty/*.yaml, rendered, no training.
#   python -m rfl.run experiment=table1      # writes results/runs/table1/table1.png, .pdf, .csv
# (its own folder, never a training run's: rfl.config.default_run_dir).
experiment:
  name: table1
  figure: table1
  sweep_dir: table1
  train: false
