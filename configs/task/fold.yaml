# @package _global_
# FoldNet on the test trajectories (evaluation.fold.config.FoldEvaluateConfig)
defaults:
  - fold_schema
  - _self_
