# SAC-TLA's encoder: a window of observations, LNGRU, temporal attention.
defaults:
  - base_model
  - _self_

# tla: temporal LNGRU + attention encoder; mlp: current observation only
encoder: tla
# observations in the window (1: no temporal sequence, an ablation)
window: 8
# LNGRU hidden size (the encoder's output size)
hidden_size: 64
# layer-normalised GRU (false: plain GRU, an ablation)
layer_norm: true
# attention over the window's hidden states (false: last hidden state, an ablation)
attention: true
# one encoder trained by the critic, read detached by the actor (false: separate encoders)
shared_encoder: true
# hidden layers of the MLP encoder (unused with encoder=tla)
mlp_hidden: [256, 256]
# hidden layers of the actor head
actor_hidden: [256, 256]
# hidden layers of each critic head
critic_hidden: [256, 256]
# LayerNorm before each hidden activation of the Q heads (RLPD, BRO; not PPO's value)
critic_layer_norm: true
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
