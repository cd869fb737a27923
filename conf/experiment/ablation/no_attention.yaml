# @package _global_
# Ablation: the last hidden state instead of attention over the window.
model:
  # attention over the window's hidden states
  attention: false
