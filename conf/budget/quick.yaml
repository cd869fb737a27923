# @package _global_
# A quick budget: a whole sweep (paper_figs: 15 training jobs and 9 heuristic ones, 2 at
# a time; ablations: 15 SAC-TLA jobs) in about 50 minutes each on a 2-core CPU machine. A
# job stops at total_frames or after max_wall_seconds of training, whichever comes first:
# at the off-policy defaults SAC, SAC-TLA and TD3 reach the frames in 6-7 minutes, PPO in
# 2, TQC hits the cap (8,000 frames). Enough to check the pipeline and see the
# curves start to separate, not to converge: use budget=full for the paper's numbers.
trainer:
  # env steps of all environments together (20 batches, 320 episodes of 100 slots)
  total_frames: 32000
  # env steps collected between updates (16 envs x 100 slots: one episode each)
  frames_per_batch: 1600
  # env steps of uniform random actions first (one batch; PPO skips it)
  init_random_frames: 1600
  # a metrics.csv row every this many frames (10 points per curve)
  eval_every_frames: 3200
  # episodes per deterministic evaluation (run side by side, so cheap)
  eval_episodes: 8
  # seed of the evaluation episodes (the same for every method and seed)
  eval_seed: 12345
  # held-out episodes of the final evaluation (evaluation.json) and their seed
  final_eval_episodes: 64
  final_eval_seed: 999
  # checkpoint cadence (one at the end anyway)
  checkpoint_every_frames: 16000
  # hard cap on training wall time per job, in seconds (start-up and the last
  # evaluation come on top: about 20 s)
  max_wall_seconds: 420
  # no tqdm bar: two jobs would garble each other's
  progress: false
  # no GIF
  gif: false
  # one intra-op thread per job: two jobs share the 2 cores
  num_threads: 1
