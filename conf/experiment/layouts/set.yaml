# @package _global_
# SAC-TLA with the set encoder (any layout, any SN / UAV count), trained across layouts.
model:
  obs_encoder: set
algorithm:
  # eager: measured faster than the compiled step for the set encoder (docs/benchmarks.md)
  compile: false
