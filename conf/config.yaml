# marl_uav.train: pick a scenario and an algorithm; every field is typed by
# marl_uav.training.config.TrainConfig.
defaults:
  - base_config
  - scenario: paper
  - env: default
  - trainer: default
  - logger: csv
  # after env and trainer: an algorithm may override their groups (mappo: env=batched)
  - algorithm: sac_tla
  # a training budget: budget=quick|full (conf/budget); none: the trainer group's values
  - optional budget: null
  - _self_
  # an experiment: a sweep grid with its launcher, experiment=paper_figs|ablations
  - optional experiment: null
  # the curated --help page (conf/hydra/help/train.yaml)
  - override hydra/help: train

# seed of torch, numpy, python and the environments
seed: 0
# auto: CUDA when present, else CPU
device: auto
# continue the run in hydra.run.dir from its last checkpoint
resume: false
# or continue from this checkpoint file (or run directory)
checkpoint: null
# modules to import first, which register algorithms from outside marl_uav
# (plugins=[my_pkg.redq]; installed packages register through entry points instead)
plugins: []

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algorithm.name}_${scenario.name}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${algorithm.name}_seed${seed}
  # a relaunch (resume=true) records itself beside the first launch's record, not over it
  output_subdir: ${marl_uav_hydra_record:${hydra.runtime.output_dir}}
  job:
    chdir: false
