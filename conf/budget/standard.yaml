# @package _global_
# The comparison's budget: 200,000 frames per learner run (2,000 episodes of 100 slots on
# 16 envs), a fixed frame count with no wall-clock cap, so a loaded machine changes how
# long a job takes, not its result. One intra-op thread per job, two jobs side by side on
# 2 cores (launcher joblib_2). Every method ends on the same 64 held-out episodes.
#   python -m marl_uav.train -m experiment=paper_figs budget=standard \
#       hydra.sweep.dir=multirun/paper_figs/standard
trainer:
  # env steps of all environments together
  total_frames: 200000
  # env steps collected between updates (16 envs x 100 slots: one episode each)
  frames_per_batch: 1600
  # env steps of uniform random actions first (PPO skips it)
  init_random_frames: 5000
  # a metrics.csv row every this many frames (20 points per curve)
  eval_every_frames: 10000
  # episodes per periodic deterministic evaluation (the curves)
  eval_episodes: 8
  # seed of the periodic evaluation episodes (the same for every method and seed)
  eval_seed: 12345
  # held-out episodes of the final evaluation (evaluation.json, summary.csv)
  final_eval_episodes: 64
  # their seed: used neither in training nor by the periodic evaluation
  final_eval_seed: 999
  # checkpoint cadence (a killed job resumes from it)
  checkpoint_every_frames: 20000
  # no wall-time cap: the frame budget ends the run
  max_wall_seconds: null
  # no tqdm bar: two jobs would garble each other's
  progress: false
  # no GIF
  gif: false
  # one intra-op thread per job: two jobs share the 2 cores
  num_threads: 1
