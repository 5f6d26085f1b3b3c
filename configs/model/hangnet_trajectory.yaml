defaults:
  - hangnet_schema
  - _self_

_target_: models.lit_hangnet.HangNetModule
net:
  _target_: models.hangnet.HangNet
  head: trajectory
lr: 1.0e-4
l2: 0.0
loss_weights: [0.033, 0.033, 0.33]
