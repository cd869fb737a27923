defaults:
  - base_logger
  - _self_

# TorchRL logger written beside metrics.csv
backend: csv
# project name (wandb)
project: marl-uav
# wandb mode: offline needs no account; online uploads
wandb_mode: offline
