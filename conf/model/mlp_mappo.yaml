# The on-policy model of mappo: MLPs on the current observation, sized for ~5,000 training
# frames/s on 2 CPU cores (MAPPO's MPE networks are 64 wide; the off-policy mlp's 256 x 3
# layers cost 4x the update, docs/benchmarks.md "On-policy at scale").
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
# hidden layers of the MLP encoder (the actor's, and IPPO's value's own)
mlp_hidden: [128, 128]
# hidden layers of the actor head after the encoder (none: a linear layer to loc, scale)
actor_hidden: []
# hidden layers of the centralised value on the global state (one pass per state, not per UAV)
critic_hidden: [256, 256]
# LayerNorm before each hidden activation of the Q heads (no Q head here)
critic_layer_norm: false
# activation of every MLP
activation: relu
# value on the global state (mappo) or on the UAV's own observation (ippo)
centralised_critic: true
# append each UAV's one-hot index to its features (parameter sharing with agent indication)
agent_id: false
# torch.compile the shared TLA encoder (unused with encoder=mlp)
compile: false
# how one observation is read: flat (the vector, sized by n_sn and n_uav) or set (any
# layout, any n_sn; the centralised value then reads the state as sets too)
obs_encoder: flat
# set encoder: size of every per-element embedding
set_embed_dim: 32
# set encoder: attention (own state as the query) or deepsets (mean + max) pooling
set_pooling: attention
