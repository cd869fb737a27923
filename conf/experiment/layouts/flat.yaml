# @package _global_
# SAC-TLA as in paper_figs (flat observation), trained across layouts.
model:
  obs_encoder: flat
