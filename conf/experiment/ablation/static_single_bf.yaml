# @package _global_
# The static heuristic with single-UAV transmission (compare with static: what coherent
# beamforming is worth without learning).
defaults:
  - override /algorithm: static

scenario:
  # coherent: all UAVs beam together; single: one UAV transmits
  beamforming: single
