hydra:
  run:
    dir: results/sweeps/quick/fig3_vision/joint_feedback_preinsert/seed4
  sweep:
    dir: results/sweeps/${scale.name}/${experiment.sweep_dir}
    subdir: ${rfl_subdir:${experiment.sweep_subdir},${hydra.job.override_dirname},${seed}}
  launcher:
    _target_: hydra_plugins.rfl_launchers.rfl_launchers.RflLocalLauncher
    n_jobs: null
    module: rfl.run
    poll_s: 0.2
    heartbeat_s: 300.0
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      seed: ${experiment.sweeps.${scale.name}.seed}
      variant: ${experiment.sweeps.${scale.name}.variant}
  help:
    app_name: rfl.run
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '== Config ==

      The composed config; override any key with key=value (an unknown key is refused):


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '%(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    disable_existing_loggers: false
  env: {}
  mode: RUN
  searchpath: []
  callbacks:
    collect_and_plot:
      _target_: rfl.sweep.callbacks.CollectAndPlot
  output_subdir: null
  overrides:
    hydra:
    - hydra.run.dir='results/sweeps/quick/fig3_vision/joint_feedback_preinsert/seed4'
    - hydra.job.num=24
    - hydra.mode=RUN
    task:
    - seed=4
    - variant=joint_feedback_preinsert
    - experiment=fig3_vision
    - scale=quick
  job:
    name: run
    chdir: false
    override_dirname: variant=joint_feedback_preinsert
    id: ???
    num: 24
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys:
        - seed
        - scale
        - experiment
        - scale.workers
        - hydra.launcher.n_jobs
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /tmp/wt3
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /tmp/wt3/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: /tmp/wt3/results/sweeps/quick/fig3_vision/joint_feedback_preinsert/seed4
    choices:
      experiment: fig3_vision
      variant: joint_feedback_preinsert
      scale: quick
      algo: ppo_atari
      model: default
      observation: vision
      residual: joint_feedback_preinsert
      curriculum: fixed
      controller: adaptive
      uncertainty: position
      fsm: default
      world: default
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: stdout
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: rfl_local
      hydra/output: default
  verbose: false
