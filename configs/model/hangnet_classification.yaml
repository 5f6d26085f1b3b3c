defaults:
  - hangnet_schema
  - _self_

_target_: models.lit_hangnet.HangNetModule
net:
  _target_: models.hangnet.HangNet
  head: classification
lr: 1.0e-4
l2: 0.01                 # x sum of squared dense-layer kernels (Keras l2(0.01))
class_weighting: true    # BCE weighted n / (2 n_c) over the training split
