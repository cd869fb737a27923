defaults:
  - base_trainer
  - _self_

# env steps of all environments together
total_frames: 200000
# env steps collected between updates (num_envs x slots)
frames_per_batch: 1600
# env steps of uniform random actions before the policy acts
init_random_frames: 5000
# deterministic evaluation (and a metrics.csv row) every this many frames
eval_every_frames: 20000
# episodes of each evaluation, run side by side
eval_episodes: 8
# seed of the evaluation episodes (fixed, so evaluations compare)
eval_seed: 12345
# held-out episodes of the final evaluation (evaluation.json) and their seed (used
# neither in training nor by the periodic evaluation)
final_eval_episodes: 64
final_eval_seed: 999
# atomic checkpoint every this many frames
checkpoint_every_frames: 20000
# stop (with a checkpoint) after this much wall time; null: no limit
max_wall_seconds: null
# tqdm progress bar
progress: true
# write a GIF of one evaluation episode at the end
gif: false
# intra-op torch threads (null: torch's default, all cores)
num_threads: null
