# The baselines' MLP with SAC-TLA's LayerNorm in the Q heads: separates what the temporal
# encoder adds from what the Q heads' layer norm adds (algorithm=sac_critic_ln).
defaults:
  - mlp
  - _self_

# LayerNorm before each hidden activation of the Q heads (RLPD, BRO; not PPO's value)
critic_layer_norm: true
# how one observation is read: flat (the vector, sized by n_sn and n_uav) or set (own
# state + set of UAVs + set of SNs: any layout, any n_sn; docs/generalisation.md)
obs_encoder: flat
# set encoder: size of every per-element embedding
set_embed_dim: 32
# set encoder: attention (own state as the query) or deepsets (mean + max) pooling
set_pooling: attention
