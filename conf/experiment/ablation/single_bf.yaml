# @package _global_
# Single-UAV transmission to the BS instead of coherent distributed beamforming.
scenario:
  # coherent: all UAVs beam together; single: one UAV transmits
  beamforming: single
