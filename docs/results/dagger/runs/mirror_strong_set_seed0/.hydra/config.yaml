seed: 0
device: auto
resume: true
checkpoint: null
plugins: []
scenario:
  name: paper_resample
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
  resample_sns: true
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
  n_uav_choices: null
  n_sn_choices: null
  area_rule: density
env:
  num_envs: 16
  backend: native
model:
  encoder: mlp
  window: 1
  hidden_size: 64
  layer_norm: true
  attention: true
  shared_encoder: false
  mlp_hidden:
  - 256
  - 256
  actor_hidden:
  - 256
  critic_hidden:
  - 256
  critic_layer_norm: false
  activation: relu
  centralised_critic: false
  agent_id: false
  compile: false
  obs_encoder: set
  set_embed_dim: 32
  set_pooling: attention
trainer:
  total_frames: 64000
  frames_per_batch: 4000
  init_random_frames: 5000
  eval_every_frames: 4000
  eval_episodes: 8
  eval_seed: 12345
  final_eval_episodes: 64
  final_eval_seed: 999
  checkpoint_every_frames: 4000
  max_wall_seconds: null
  progress: true
  gif: false
  num_threads: 1
logger:
  backend: csv
  project: marl-uav
  wandb_mode: offline
algorithm:
  name: dagger
  gamma: 1.0
  lr: 0.001
  max_grad_norm: 10.0
  compile: false
  samples: 64
  horizon: 30
  iterations: 1
  temperature: 0.5
  noise_std: 0.3
  method: mppi
  elites: 16
  seed: 0
  num_threads: 1
  loss: nll
  entropy_coef: 0.001
  batch_size: 256
  bc_updates: 3000
  updates_per_round: 1500
  beta: 1.0
  beta_decay: 0.5
  dataset_size: 200000
  label_dir: null
  student_proposal: true
  chunk: 64
  init_actor: null
  teacher_rounds:
  - 0
  - 12
  teacher_samples:
  - 64
  - 256
  teacher_iterations:
  - 1
  - 3
  regret_weight: 0.0
  mirror_labels: true
