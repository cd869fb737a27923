# @package _global_
# Field-independent policies (docs/generalisation.md): SAC-TLA trained across layouts
# (scenario=paper_resample, a new SN layout every episode) with the flat observation and
# with the set encoder, 3 seeds, 2 jobs side by side. The fixed-layout SAC-TLA is
# paper_figs' sac_tla row. The variants are the configs of conf/experiment/layouts/.
#   python -m marl_uav.train -m experiment=layouts budget=standard \
#       hydra.sweep.dir=multirun/layouts/standard
#   python -m marl_uav.experiments.research.generalisation --checkpoint multirun/layouts/standard/set_seed0
# A killed sweep: the same command with resume=true skips finished jobs and resumes the
# others from their last checkpoint.
defaults:
  - override /scenario: paper_resample
  - override /algorithm: sac_tla
  - override /hydra/launcher: joblib_2
  - _self_

hydra:
  sweeper:
    params:
      # the set encoder first: the slower runs, so the two job slots stay busy
      +experiment/layouts: set,flat
      seed: 0,1,2
  sweep:
    dir: multirun/layouts/${now:%Y-%m-%d_%H-%M-%S}
    # the variant and seed name each run's folder (stable when the grid changes)
    subdir: ${hydra:runtime.choices.experiment/layouts}_seed${seed}
