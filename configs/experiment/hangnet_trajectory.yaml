# @package _global_
# Ours: one model for all 51 CoM points.
defaults:
  - override /model: hangnet_trajectory
run_name: hangnet_trajectory
