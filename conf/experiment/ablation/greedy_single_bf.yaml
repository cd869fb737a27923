# @package _global_
# The greedy heuristic with single-UAV transmission (compare with greedy: what coherent
# beamforming is worth without learning).
defaults:
  - override /algorithm: greedy

scenario:
  # coherent: all UAVs beam together; single: one UAV transmits
  beamforming: single
