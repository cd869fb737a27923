# The baselines' model: MLPs on the current observation.
defaults:
  - base_model
  - _self_

# tla: temporal LNGRU + attention encoder; mlp: current observation only
encoder: mlp
# observations in the window (must be 1 for mlp)
window: 1
# LNGRU hidden size (unused with encoder=mlp)
hidden_size: 64
# layer norm (unused with encoder=mlp)
layer_norm: true
# attention (unused with encoder=mlp)
attention: true
# shared encoder (unused with encoder=mlp: the MLP is part of each network)
shared_encoder: false
# hidden layers of the MLP encoder
mlp_hidden: [256, 256]
# hidden layers of the actor head after the encoder
actor_hidden: [256]
# hidden layers of each critic head after the encoder
critic_hidden: [256]
# LayerNorm before each hidden activation of the Q heads (RLPD, BRO; not PPO's value)
critic_layer_norm: false
# activation of every MLP
activation: relu
# critic on the global state and all actions (MASAC-style); off in the paper
centralised_critic: false
# append each UAV's one-hot index to its features (parameter sharing with agent indication)
agent_id: false
# torch.compile the shared TLA encoder and its target (fewer kernels; the first updates
# and each new batch shape pay the compilation, about a minute in all)
compile: false
# how one observation is read: flat (the vector, sized by n_sn and n_uav) or set (own
# state + set of UAVs + set of SNs: any layout, any n_sn; docs/generalisation.md)
obs_encoder: flat
# set encoder: size of every per-element embedding
set_embed_dim: 32
# set encoder: attention (own state as the query) or deepsets (mean + max) pooling
set_pooling: attention
