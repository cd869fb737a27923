# @package _global_
# Ablation: a plain GRU instead of the layer-normalised one.
model:
  # layer-normalised GRU
  layer_norm: false
