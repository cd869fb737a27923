# @package _global_
# SAC-TLA's ablations (no temporal window, plain GRU, no attention, single-UAV
# transmission instead of coherent beamforming) and the greedy and static heuristics with
# single-UAV transmission: 6 variants x 3 seeds on the paper scenario, 2 jobs side by
# side. The full SAC-TLA and the coherent heuristics are paper_figs' rows (add
# +experiment/ablation=none to run SAC-TLA here too). The variants are the configs of
# conf/experiment/ablation/ (each sets one key; the heuristic ones also pick the algorithm).
#   python -m marl_uav.train -m experiment=ablations budget=standard \
#       hydra.sweep.dir=multirun/ablations/standard
#   python -m marl_uav.results.plots sweep_dir=multirun/ablations/standard
# A killed sweep: the same command with resume=true skips finished jobs and resumes the
# others from their last checkpoint.
defaults:
  - override /scenario: paper
  - override /hydra/launcher: joblib_2
  - _self_

hydra:
  sweeper:
    # the grid (a Cartesian product); learners first so the two job slots stay busy
    params:
      +experiment/ablation: no_window,no_layer_norm,no_attention,single_bf,greedy_single_bf,static_single_bf
      seed: 0,1,2
  sweep:
    # one folder per sweep, named so that plots find it
    dir: multirun/ablations/${now:%Y-%m-%d_%H-%M-%S}
    # the variant and seed name each run's folder (stable when the grid changes)
    subdir: ${hydra:runtime.choices.experiment/ablation}_seed${seed}
