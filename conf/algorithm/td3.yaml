# TD3 (Fujimoto et al., 2018): deterministic actor, twin critics, target policy smoothing,
# delayed actor updates; parameters shared by all UAVs. A paper baseline (MLP model).
defaults:
  - td3_schema
  - /model@_global_.model: mlp
  - _self_

# registered name (marl_uav.algorithms)
name: td3
# discount factor
gamma: 0.95
# Adam learning rate of the actor and the critics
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
# std of the Gaussian exploration noise on collected actions (actions in [-1, 1])
exploration_sigma: 0.1
# std of the target policy smoothing noise
policy_noise: 0.2
# the smoothing noise is clipped to [-noise_clip, noise_clip]
noise_clip: 0.5
# critic steps per actor (and target) step
policy_delay: 2
# critics in the ensemble (twin Q)
num_qvalue_nets: 2
