# @package _global_
# Thesis 7.1.1: one HangNet regression model per time step: target_step=T (0..50).
defaults:
  - override /model: hangnet_regression
run_name: hangnet_regression_t${target_step}
