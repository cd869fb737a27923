hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algorithm.name}_${scenario.name}
  sweep:
    dir: $SWEEPS/ablations
    subdir: ${hydra:runtime.choices.experiment/ablation}_seed${seed}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 2
    backend: null
    prefer: processes
    require: null
    verbose: 1
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      +experiment/ablation: no_window,no_layer_norm,no_attention,single_bf,greedy_single_bf,static_single_bf
      seed: 0,1,2
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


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
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.sweep.dir=$SWEEPS/ablations
    - hydra.mode=MULTIRUN
    task:
    - experiment=ablations
    - budget=standard
    - seed=0,1
    - resume=true
  job:
    name: train
    chdir: false
    override_dirname: budget=standard,experiment=ablations,resume=true,seed=0,1
    id: ???
    num: ???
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
    cwd: $WORKTREE
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: $WORKTREE/conf
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      experiment: ablations
      budget: standard
      logger: csv
      trainer: default
      env: default
      algorithm: sac_tla
      model: tla
      scenario: paper
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: joblib_2
      hydra/output: default
  verbose: false
seed: 0
device: auto
resume: true
checkpoint: null
scenario:
  name: paper
  n_sn: 60
  n_uav: 4
  area_size: 400.0
  bs_position:
  - 1000.0
  - 1000.0
  - 0.0
  altitude: 100.0
  slot_length: 1.0
  move_time: 0.5
  v_max: 20.0
  d_min: 10.0
  comm_radius: 100.0
  episode_length: 100
  data_bits: 100000.0
  carrier_hz: 2400000000.0
  noise_dbm: -110.0
  bandwidth_sn: 1000000.0
  bandwidth_uav: 1000000.0
  bandwidth_bs: 1000000.0
  power_sn: 0.1
  power_uav: 0.1
  los_a: 9.61
  los_b: 0.16
  eta_los_db: 1.0
  eta_nlos_db: 20.0
  path_loss_exponent: 2.0
  w_aoi: 0.1
  w_energy: null
  w_coverage: 0.05
  penalty_oob: 1.0
  penalty_collision: 1.0
  layout_seed: 0
  resample_sns: false
  beamforming: coherent
  g2a_timing: sum
  blade_power: 79.86
  induced_power: 88.63
  tip_speed: 120.0
  rotor_induced_velocity: 4.03
  fuselage_drag_ratio: 0.6
  air_density: 1.225
  rotor_solidity: 0.05
  rotor_disc_area: 0.503
env:
  num_envs: 16
  backend: native
model:
  encoder: tla
  window: 8
  hidden_size: 64
  layer_norm: true
  attention: true
  shared_encoder: true
  mlp_hidden:
  - 256
  - 256
  actor_hidden:
  - 256
  - 256
  critic_hidden:
  - 256
  - 256
  critic_layer_norm: true
  activation: relu
  centralised_critic: false
  agent_id: false
  compile: false
trainer:
  total_frames: 200000
  frames_per_batch: 1600
  init_random_frames: 5000
  eval_every_frames: 10000
  eval_episodes: 8
  eval_seed: 12345
  final_eval_episodes: 64
  final_eval_seed: 999
  checkpoint_every_frames: 20000
  max_wall_seconds: null
  progress: false
  gif: false
  num_threads: 1
logger:
  backend: csv
  project: marl-uav
  wandb_mode: offline
algorithm:
  name: sac_tla
  gamma: 0.95
  lr: 0.0003
  max_grad_norm: 10.0
  compile: null
  batch_size: 64
  buffer_size: 200000
  utd_ratio: 0.25
  tau: 0.005
  reward_scale: 0.1
  n_steps: 3
  team_reward: false
  alpha_init: 0.01
  target_entropy: null
  num_qvalue_nets: 2
