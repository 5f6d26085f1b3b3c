# @package _global_
# The unfolding replay (evaluation.unfold.config.UnfoldEvaluateConfig; the scene: synth.replay.unfold.SceneConfig)
defaults:
  - unfold_schema
  - _self_
