# TQC (Kuznetsov et al., 2020): SAC's actor with quantile critics whose pooled target drops
# the largest atoms; parameters shared by all UAVs. A paper baseline (MLP model).
defaults:
  - tqc_schema
  - /model@_global_.model: mlp
  - _self_

# registered name (marl_uav.algorithms)
name: tqc
# discount factor
gamma: 0.95
# Adam learning rate of every network and of the entropy coefficient
lr: 3.0e-4
# torch.compile the whole gradient step (null: auto, on for runs of 10,000+ updates)
compile: null
# gradient clipping (null: none)
max_grad_norm: 10.0
# env frames per gradient step (each frame holds every UAV)
batch_size: 64
# env frames in the replay buffer
buffer_size: 200000
# gradient steps per collected env frame
utd_ratio: 0.25
# Polyak factor of the target networks
tau: 0.005
# rewards are multiplied by this in the loss (value scale); metrics keep the env's
reward_scale: 0.1
# steps of each bootstrapped return (1: one-step TD; n-step returns are rebuilt at sampling)
n_steps: 3
# learn from the mean of the UAVs' rewards (cooperative) instead of each UAV's own
team_reward: false
# initial entropy coefficient (tuned automatically)
alpha_init: 0.01
# target entropy per agent; null: -action_dim
target_entropy: null
# critics in the ensemble (TQC's N=2 setting: 5 made an update 6x SAC's at batch 64 and
# 14x at 256; 2 keeps 25 quantiles and drops the same 8 % of the pooled atoms, 4 of 50)
num_qvalue_nets: 2
# quantiles per critic (critic output: ..., n_agents, n_quantiles)
n_quantiles: 25
# largest target atoms dropped per critic (times num_qvalue_nets in all)
top_quantiles_to_drop_per_net: 2
