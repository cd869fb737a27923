# @package _global_
# Ablation: no temporal sequence (a window of one observation).
model:
  # observations in the window
  window: 1
