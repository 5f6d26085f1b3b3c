# @package _global_
# Thesis 7.1.2: HangNet classification, Adam 1e-4, batch 32, 10 epochs, weighted BCE, L2 0.01.
defaults:
  - override /model: hangnet_classification
run_name: hangnet_classification
