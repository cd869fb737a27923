seed: 2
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
  attention: false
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
