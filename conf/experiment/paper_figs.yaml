# @package _global_
# The paper's figures (arXiv 2502.09038): the learners, SAC with the Q heads' layer norm
# (sac_critic_ln, the control for SAC-TLA's temporal encoder) and the three heuristics on
# the paper scenario, 3 seeds each, 2 jobs side by side. Pick a budget:
#   python -m marl_uav.train -m experiment=paper_figs budget=standard \
#       hydra.sweep.dir=multirun/paper_figs/standard        # the comparison (hours)
#   python -m marl_uav.train -m experiment=paper_figs budget=quick   # a smoke test
#   python -m marl_uav.train -m experiment=paper_figs budget=full hydra/launcher=slurm
#   python -m marl_uav.results.plots sweep_dir=multirun/paper_figs/standard
# A killed sweep: the same command with resume=true skips finished jobs and resumes the
# others from their last checkpoint. More seeds: add seed=0,1,2,3,4 (the command line wins
# over the grid below).
defaults:
  - override /scenario: paper
  - override /hydra/launcher: joblib_2
  - _self_

hydra:
  sweeper:
    # the grid (a Cartesian product); the slowest learners first so the two job slots
    # stay busy to the end
    params:
      algorithm: sac_tla,tqc,sac_critic_ln,sac,td3,ppo,greedy,static,random
      seed: 0,1,2
  sweep:
    # one folder per sweep, named so that plots find it
    dir: multirun/paper_figs/${now:%Y-%m-%d_%H-%M-%S}
    # the algorithm and seed name each run's folder (stable when the grid changes)
    subdir: ${algorithm.name}_seed${seed}
