# marl_uav.evaluate: a trained run (checkpoint=PATH) or a heuristic (algorithm=static) over
# deterministic episodes; every field is typed by marl_uav.evaluate.EvaluateConfig.
defaults:
  - base_evaluate
  # used by heuristics; a checkpoint brings its own (n_sn and n_uav change for a size-free one)
  - scenario: paper
  # null: taken from the checkpoint; set it (random, static, greedy) to evaluate a heuristic
  - algorithm: null
  - _self_
  # the curated --help page (conf/hydra/help/evaluate.yaml)
  - override hydra/help: evaluate

# a checkpoint file (.pt) or the run directory that holds checkpoints/last.pt
checkpoint: null
# a policy export instead: a name in docs/results/policies/ (sac_tla_paper) or a .pt path
policy: null
# episodes run side by side, each from its own start
episodes: 10
# seed of the episodes' starts (and of the random heuristic)
seed: 0
# write a GIF of one episode, started from `seed`
gif: true
# slots in the GIF (it has gif_steps + 1 frames); null: the whole episode
gif_steps: null
# frames per second of the GIF
gif_fps: 8
# dots per inch of the GIF frames (100: 720 x 640 pixels)
gif_dpi: 100
# auto: CUDA when present, else CPU
device: auto
# modules to import first, which register algorithms from outside marl_uav (a checkpoint's
# recorded plugin is never imported by itself)
plugins: []
# tqdm bars over the evaluation's slots and the GIF's frames (on a terminal only)
progress: true

hydra:
  run:
    dir: outputs/eval/${now:%Y-%m-%d}/${now:%H-%M-%S}_${marl_uav_eval_name:${oc.select:algorithm.name,null},${policy},${checkpoint}}
  sweep:
    dir: multirun/eval/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${marl_uav_eval_name:${oc.select:algorithm.name,null},${policy},${checkpoint}}_seed${seed}
  job:
    chdir: false
