# @package _global_
# The full SAC-TLA (window, layer-norm GRU, attention, coherent beamforming): no change.
