# @package _global_
# PPO's tuning at the comparison's budget (docs/tuning.md "PPO"): the same frames, episodes
# and evaluation as paper_figs, seed 0 (a run is ~6 core-minutes; the best settings then
# get seed 1 too). Stage 1 is the grid below (discount, learning rate, value scale);
# stage 2 varies epochs, minibatch and entropy around the stage-1 winner on the command
# line (it wins over the grid). Settings are picked on the periodic evaluation (seed
# 12345), never on the held-out episodes of evaluation.json.
#   python -m marl_uav.train -m experiment=ppo_tuning budget=standard \
#       hydra.sweep.dir=multirun/ppo_tuning/stage1
#   python -m marl_uav.train -m experiment=ppo_tuning budget=standard \
#       algorithm.gamma=G algorithm.lr=LR algorithm.reward_scale=RS \
#       algorithm.ppo_epochs=5,20 algorithm.minibatch_size=200,1600 \
#       hydra.sweep.dir=multirun/ppo_tuning/stage2
defaults:
  - override /scenario: paper
  - override /algorithm: ppo
  - _self_

hydra:
  sweeper:
    params:
      algorithm.gamma: 0.95,0.99
      algorithm.lr: 3e-4,1e-3
      algorithm.reward_scale: 1.0,0.1
      seed: 0
  sweep:
    dir: multirun/ppo_tuning/${now:%Y-%m-%d_%H-%M-%S}
    # every tuned value names the run's folder
    subdir: g${algorithm.gamma}_lr${algorithm.lr}_rs${algorithm.reward_scale}_ep${algorithm.ppo_epochs}_mb${algorithm.minibatch_size}_ent${algorithm.entropy_coef}_seed${seed}
