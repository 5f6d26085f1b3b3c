# @package _global_
# The ironing replay (evaluation.iron.config.IronEvaluateConfig; synth.replay.iron.IroningSceneConfig,
# pipelines.iron.ControllerConfig)
defaults:
  - iron_schema
  - _self_

iron:
  controller:
    approach_height: 0.03   # m: the replay's short approach (the controller's default 0.05 m is for a robot's)
