hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algorithm.name}_${scenario.name}
  sweep:
    dir: $RUNS/dagger
    subdir: mirror_strong_set_seed${seed}
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: marl_uav.train
    header: marl_uav.train trains a policy, or scores a heuristic, on the UAV data-forwarding
      task
    footer: 'Every option and the files a run writes: docs/guide.md'
    template: "usage: python -m marl_uav.train [group=option ...] [key=value ...]\
      \ [-m] [--cfg job]\n\nTrains one algorithm on one scenario (the paper's SAC-TLA\
      \ on 'paper' by default) and\nwrites metrics.csv, evaluation.json, checkpoints/last.pt\
      \ and config.yaml into its run\ndirectory, outputs/<date>/<time>_<algorithm>_<scenario>/.\n\
      \nGroups (group=option):\n  algorithm    ${marl_uav_options:algorithm}\n   \
      \            default sac_tla; random, static, greedy and mppi only evaluate\n\
      \  scenario     ${marl_uav_options:scenario}\n               default paper (60\
      \ SNs, 4 UAVs, 400 m x 400 m)\n  model        ${marl_uav_options:model}\n  \
      \             default: the algorithm's own (sac_tla: tla)\n  budget       ${marl_uav_options:budget}\n\
      \               default none: the trainer's values below\n  experiment   ${marl_uav_options:experiment}\n\
      \               sweep grids, run with -m\n  logger       ${marl_uav_options:logger}\n\
      \               default csv, beside metrics.csv\n\nCommon keys (key=value, with\
      \ their defaults):\n  seed=0                          seed of torch, numpy and\
      \ the environments\n  device=auto                     auto (CUDA when present),\
      \ cpu or cuda:N\n  trainer.total_frames=200000     env frames to train on (all\
      \ environments together)\n  trainer.max_wall_seconds=null   stop, with a checkpoint,\
      \ after this many seconds\n  trainer.eval_every_frames=20000 a deterministic\
      \ evaluation and a metrics.csv row\n  trainer.progress=true           progress\
      \ bars (off when stderr is not a terminal)\n  trainer.num_threads=null     \
      \   torch intra-op threads (null: all cores)\n  env.num_envs=16            \
      \     environments stepped together\n  scenario.n_sn=60                sensor\
      \ nodes\n  scenario.n_uav=4                UAVs (agents)\n  model.window=8 \
      \                 SAC-TLA's temporal window (1: ablation)\n  model.obs_encoder=flat\
      \          set: read SNs and UAVs as sets (any field size)\n  resume=false \
      \                   true: continue the run in hydra.run.dir\n  checkpoint=null\
      \                 start from a checkpoint (.pt or run directory)\n  plugins=[]\
      \                      modules that register outside algorithms (plugins=[my_pkg])\n\
      \nExamples:\n  python -m marl_uav.train scenario=small trainer.total_frames=50000\
      \ seed=3\n  python -m marl_uav.train algorithm=greedy\n  python -m marl_uav.train\
      \ resume=true hydra.run.dir=outputs/<date>/<time>_sac_tla_paper\n  python -m\
      \ marl_uav.train -m seed=0,1,2 algorithm=sac_tla,sac\n\nFlags: --cfg job prints\
      \ the composed config (with the overrides given) instead of\ntraining; -m runs\
      \ a sweep; --hydra-help lists Hydra's own flags and groups.\nEvery option and\
      \ the files a run writes: docs/guide.md"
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
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks: {}
  output_subdir: ${marl_uav_hydra_record:${hydra.runtime.output_dir}}
  overrides:
    hydra:
    - hydra.sweep.dir=$RUNS/dagger
    - hydra.sweep.subdir=mirror_strong_set_seed${seed}
    - hydra.mode=MULTIRUN
    task:
    - algorithm=dagger
    - trainer.num_threads=1
    - trainer.frames_per_batch=4000
    - trainer.eval_every_frames=4000
    - trainer.checkpoint_every_frames=4000
    - algorithm.student_proposal=True
    - algorithm.bc_updates=3000
    - algorithm.updates_per_round=1500
    - scenario=paper_resample
    - model.obs_encoder=set
    - trainer.total_frames=64000
    - algorithm.teacher_rounds=[0,12]
    - algorithm.teacher_samples=[64,256]
    - algorithm.teacher_iterations=[1,3]
    - algorithm.mirror_labels=True
    - seed=0
    - resume=True
  job:
    name: train
    chdir: false
    override_dirname: algorithm.bc_updates=3000,algorithm.mirror_labels=True,algorithm.student_proposal=True,algorithm.teacher_iterations=[1,3],algorithm.teacher_rounds=[0,12],algorithm.teacher_samples=[64,256],algorithm.updates_per_round=1500,algorithm=dagger,model.obs_encoder=set,resume=True,scenario=paper_resample,seed=0,trainer.checkpoint_every_frames=4000,trainer.eval_every_frames=4000,trainer.frames_per_batch=4000,trainer.num_threads=1,trainer.total_frames=64000
    id: '0'
    num: 0
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: .
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: $RUNS/dagger/mirror_strong_set_seed0
    choices:
      experiment: null
      budget: null
      algorithm: dagger
      model: mlp
      logger: csv
      trainer: default
      env: default
      scenario: paper_resample
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: train
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
