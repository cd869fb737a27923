# The baselines' MLP with SAC-TLA's LayerNorm in the Q heads: separates what the temporal
# encoder adds from what the Q heads' layer norm adds (algorithm=sac_critic_ln).
defaults:
  - mlp
  - _self_

# LayerNorm before each hidden activation of the Q heads (RLPD, BRO; not PPO's value)
critic_layer_norm: true
