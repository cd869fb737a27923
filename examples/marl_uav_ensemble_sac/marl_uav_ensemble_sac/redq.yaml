# algorithm=redq: REDQConfig's defaults (SAC's, inherited from SACConfig, and its ensemble of
# 10 critics), on the MLP model; any field on the command line, algorithm.num_qvalue_nets=5.
defaults:
  - redq_schema
  - /model@_global_.model: mlp
  - _self_

# registered name (marl_uav_ensemble_sac.redq)
name: redq
