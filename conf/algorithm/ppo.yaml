# PPO (clipped, with GAE): on-policy; parameters shared by all UAVs. A paper baseline (MLP
# model). With model=tla, model.shared_encoder=true gives the policy and the value one TLA
# trunk trained by the whole loss, false an encoder each. The trainer skips its random
# warm-up frames for on-policy algorithms.
defaults:
  - ppo_schema
  - /model@_global_.model: mlp
  - _self_

# registered name (marl_uav.algorithms)
name: ppo
# discount factor (tuned: 0.95, as the off-policy algorithms'; docs/tuning.md "PPO")
gamma: 0.95
# Adam learning rate of the policy and the value
lr: 3.0e-4
# gradient clipping (null: none)
max_grad_norm: 0.5
# GAE's lambda
gae_lambda: 0.95
# PPO's ratio clipping epsilon
clip_epsilon: 0.2
# weight of the entropy bonus
entropy_coef: 0.01
# weight of the value loss
critic_coef: 0.5
# value loss: l2, l1 or smooth_l1
critic_loss: smooth_l1
# standardise the advantage per minibatch (each agent separately)
normalize_advantage: true
# passes over each collected batch (trainer.frames_per_batch frames; tuned: 20)
ppo_epochs: 20
# env frames (each holds every UAV) per minibatch
minibatch_size: 400
# rewards are multiplied by this before GAE (value scale; tuned: 0.1); metrics keep the env's
reward_scale: 0.1
