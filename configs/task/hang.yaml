# @package _global_
# HangNet on the test split and the release choice replayed (evaluation.hang.config.HangEvaluateConfig)
defaults:
  - hang_schema
  - _self_
