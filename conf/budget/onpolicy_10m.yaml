# @package _global_
# On-policy MARL at scale (mappo / ippo): 10M frames per run (306 batches of 1,024 envs x 32
# slots: 10,027,008, so no batch is cut), no wall-clock cap. Two threads per job (one job at a time:
# the update is matmul-bound and uses both cores).
#   python -m marl_uav.train algorithm=mappo budget=onpolicy_10m seed=0 \
#       hydra.run.dir=runs/onpolicy/mappo_seed0
env:
  # 1,024 environments stepped together (32 slots each per batch)
  num_envs: 1024
trainer:
  # env steps of all environments together (306 x 32,768: a whole number of batches)
  total_frames: 10027008
  # env steps collected between updates (1,024 envs x 32 slots)
  frames_per_batch: 32768
  # on-policy: no random warm-up
  init_random_frames: 0
  # a metrics.csv row every this many frames (10 batches: 31 points per curve)
  eval_every_frames: 327680
  # episodes per periodic deterministic evaluation (the curves)
  eval_episodes: 8
  # seed of the periodic evaluation episodes (the same for every method and seed)
  eval_seed: 12345
  # held-out episodes of the final evaluation (evaluation.json, summary rows)
  final_eval_episodes: 64
  # their seed: used neither in training nor by the periodic evaluation
  final_eval_seed: 999
  # checkpoint cadence: a killed run loses at most 10 batches
  checkpoint_every_frames: 327680
  # no wall-time cap: the frame budget ends the run
  max_wall_seconds: null
  # no tqdm bar in logs
  progress: false
  # no GIF
  gif: false
  # intra-op torch threads: both cores
  num_threads: 2
