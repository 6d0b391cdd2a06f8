# rfl root config. Every group and key is typed by rfl/config/schemas.py (RflConfig).
defaults:
  - rfl_schema
  - world: default
  - fsm: default
  - uncertainty: both
  - controller: adaptive   # the paper's black box (Johannsmeier et al. 2019); impedance: the fixed law
  - curriculum: adaptive
  - residual: hybrid
  - observation: proprio
  - model: default     # the networks' sizes (conf/model)
  - algo: ppo
  - scale: smoke
  - variant: null      # a named combination of the groups above (conf/variant)
  - experiment: null   # a paper figure's preset and its sweep (conf/experiment)
  - override hydra/launcher: rfl_local  # one process per job: a crashed job ends alone
  - override hydra/job_logging: stdout  # no run.log: nothing is written before the run's lock
  - _self_

seed: 0   # seeds everything, once, at the start of a run

hydra:
  # rfl.run writes .hydra/ itself, once it holds the run directory's lock (rfl/learn/runlock.py).
  output_subdir: null
  help:
    # rfl.run --help prints the project's page first (rfl/run.py, help_page); then this.
    app_name: rfl.run
    template: |
      == Config ==
      The composed config; override any key with key=value (an unknown key is refused):

      $CONFIG

      ${hydra.help.footer}
  run:
    # Deterministic from the config, so relaunching the same command resumes the run; a
    # preset that only renders (experiment=table1) gets results/runs/<its figure> instead.
    dir: ${rfl_run_dir:${experiment.train},${experiment.figure},results/runs/${scale.name}/${residual.name}-${curriculum.name}-${uncertainty.name}-${observation.name}/seed${seed}}
  sweep:
    # A sweep's runs: results/sweeps/<scale>/<experiment or adhoc>/<the job's overrides>/seed<n>
    # (experiment.sweep_subdir; presets name their own). rfl_dirname shortens a long override
    # list to its first 80 characters plus a hash of the whole.
    dir: results/sweeps/${scale.name}/${experiment.sweep_dir}
    subdir: ${rfl_subdir:${experiment.sweep_subdir},${hydra.job.override_dirname},${seed}}
  callbacks:
    collect_and_plot:  # after a sweep: results.csv and figures/ in the sweep directory
      _target_: rfl.sweep.callbacks.CollectAndPlot
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [seed, scale, experiment, scale.workers, hydra.launcher.n_jobs]
