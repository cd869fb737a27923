# A few seconds of training: smoke tests and CI.
defaults:
  - base_trainer
  - _self_

# env steps of all environments together
total_frames: 800
# env steps collected between updates
frames_per_batch: 200
# env steps of random actions first
init_random_frames: 200
# evaluation cadence
eval_every_frames: 400
# episodes per evaluation
eval_episodes: 2
# seed of the evaluation episodes
eval_seed: 12345
# held-out episodes of the final evaluation (evaluation.json) and their seed
final_eval_episodes: 2
final_eval_seed: 999
# checkpoint cadence
checkpoint_every_frames: 400
# wall time limit
max_wall_seconds: null
# progress bar
progress: false
# GIF at the end
gif: false
# intra-op torch threads (null: torch's default, all cores)
num_threads: null
