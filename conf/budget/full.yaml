# @package _global_
# The training length of a paper (10,000 episodes of 100 slots per run, 16 envs):
# for a GPU or a cluster (hydra/launcher=slurm or ray_cluster), hours per job.
trainer:
  # env steps of all environments together
  total_frames: 1000000
  # env steps collected between updates (16 envs x 100 slots)
  frames_per_batch: 1600
  # env steps of uniform random actions first
  init_random_frames: 16000
  # a metrics.csv row every this many frames (50 points per curve)
  eval_every_frames: 20000
  # episodes per deterministic evaluation
  eval_episodes: 32
  # seed of the evaluation episodes (the same for every method and seed)
  eval_seed: 12345
  # held-out episodes of the final evaluation (evaluation.json) and their seed
  final_eval_episodes: 64
  final_eval_seed: 999
  # checkpoint cadence (a killed job resumes from it)
  checkpoint_every_frames: 50000
  # no wall-time cap (the frame budget ends the run)
  max_wall_seconds: null
  # no tqdm bar in sweep logs
  progress: false
  # no GIF
  gif: false
