# @package _global_
# The paper's figures (arXiv 2502.09038): the five learners and the three heuristics on
# the paper scenario, 3 seeds each, 2 jobs side by side. Pick a budget:
#   python -m marl_uav.train -m experiment=paper_figs budget=quick   # ~1 h on 2 CPU cores
#   python -m marl_uav.train -m experiment=paper_figs budget=full hydra/launcher=slurm
#   python -m marl_uav.plots sweep_dir=multirun/paper_figs/<date>_<time>
# More seeds: add seed=0,1,2,3,4 (the command line wins over the grid below).
defaults:
  - override /scenario: paper
  - override /hydra/launcher: joblib_2
  - _self_

hydra:
  sweeper:
    # the grid (a Cartesian product); the slowest learner first so the two job slots
    # stay busy to the end
    params:
      algorithm: tqc,sac_tla,td3,sac,ppo,greedy,static,random
      seed: 0,1,2
  sweep:
    # one folder per sweep, named so that plots find it
    dir: multirun/paper_figs/${now:%Y-%m-%d_%H-%M-%S}
