# The greedy heuristic: evaluation only (no training), same outputs as a trained run.
defaults:
  - greedy_schema
  - /model@_global_.model: mlp
  - _self_

# registered name (marl_uav.algorithms)
name: greedy
