# On-policy learners at scale (mappo, ippo): large collected batches from env=batched.
defaults:
  - base_trainer
  - _self_

# env steps of all environments together
total_frames: 2000000
# env steps collected between updates (1,024 envs x 32 slots with env=batched)
frames_per_batch: 32768
# no random warm-up: on-policy learners start from their policy
init_random_frames: 0
# deterministic evaluation (and a metrics.csv row) every this many frames (10 batches)
eval_every_frames: 327680
# episodes of each evaluation, run side by side
eval_episodes: 8
# seed of the evaluation episodes (fixed, so evaluations compare)
eval_seed: 12345
# held-out episodes of the final evaluation (evaluation.json) and their seed
final_eval_episodes: 64
final_eval_seed: 999
# atomic checkpoint every this many frames (10 batches)
checkpoint_every_frames: 327680
# stop (with a checkpoint) after this much wall time; null: no limit
max_wall_seconds: null
# tqdm progress bar
progress: true
# write a GIF of one evaluation episode at the end
gif: false
# intra-op torch threads (null: torch's default, all cores)
num_threads: null
