# @package _global_
# Table I: the curriculum parameters of conf/uncertainty/*.yaml, rendered, no training.
#   python -m rfl.run experiment=table1      # writes <run dir>/table1.png, .pdf, .csv
experiment:
  name: table1
  figure: table1
  sweep_dir: table1
  train: false
