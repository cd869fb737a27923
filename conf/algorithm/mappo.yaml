# MAPPO: PPO with a centralised value on the global state, value and advantage
# normalisation, few epochs over large batches (env=batched, trainer=onpolicy: 1,024 envs x
# 32 slots). One actor shared by all UAVs, acting on its own observation.
defaults:
  - mappo_schema
  - /model@_global_.model: mlp_mappo
  - override /env@_global_.env: batched
  - override /trainer@_global_.trainer: onpolicy
  - _self_

# registered name (marl_uav.algorithms)
name: mappo
# discount factor (PPO's tuned 0.95)
gamma: 0.95
# Adam learning rate of the policy and the value (MAPPO's MPE setting)
lr: 5.0e-4
# gradient clipping (null: none)
max_grad_norm: 0.5
# torch.compile the whole gradient step: off, it does not pay here (the step is ~75 %
# matmuls; compiled it ran no faster after ~80 s of compilation, docs/benchmarks.md)
compile: false
# GAE's lambda
gae_lambda: 0.95
# PPO's ratio clipping epsilon
clip_epsilon: 0.2
# weight of the entropy bonus
entropy_coef: 0.01
# weight of the value loss
critic_coef: 0.5
# value loss: l2, l1 or smooth_l1 (on normalised targets)
critic_loss: smooth_l1
# standardise the advantage per minibatch (each agent separately)
normalize_advantage: true
# passes over each collected batch
ppo_epochs: 5
# env frames (each holds every UAV) per minibatch: 16 per batch of 32,768, so a batch makes
# 80 gradient steps as the tuned PPO's does (a step's FLOPs per frame do not depend on it;
# at 8,192, 20 steps a batch, MAPPO learned per frame 4x slower: AoI 14.0 at 1.3M frames)
minibatch_size: 2048
# rewards are multiplied by this before GAE (1: ValueNorm standardises the targets)
reward_scale: 1.0
# standardise the value targets by running moments (MAPPO's ValueNorm)
value_norm: true
# decay of ValueNorm's moments per collected batch
value_norm_decay: 0.99
