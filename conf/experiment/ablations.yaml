# @package _global_
# SAC-TLA's ablations (no temporal window, plain GRU, no attention) and single-UAV
# transmission instead of coherent beamforming, beside the full SAC-TLA: 5 variants x 3
# seeds on the paper scenario, 2 jobs side by side. The variants are the configs of
# conf/experiment/ablation/ (each sets one key; none sets nothing).
#   python -m marl_uav.train -m experiment=ablations budget=quick
#   python -m marl_uav.plots sweep_dir=multirun/ablations/<date>_<time>
defaults:
  - override /scenario: paper
  - override /algorithm: sac_tla
  - override /hydra/launcher: joblib_2
  - _self_

hydra:
  sweeper:
    # the grid (a Cartesian product)
    params:
      +experiment/ablation: none,no_window,no_layer_norm,no_attention,single_bf
      seed: 0,1,2
  sweep:
    # one folder per sweep, named so that plots find it
    dir: multirun/ablations/${now:%Y-%m-%d_%H-%M-%S}
    # the variant in each run's folder name
    subdir: ${hydra.job.num}_${hydra:runtime.choices.experiment/ablation}_seed${seed}
