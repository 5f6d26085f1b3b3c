# @package _global_
# Ours, for 2 CPU cores at the thesis's 224 px: FoldNet from HED's VGG-16 with conv blocks 1-4 frozen,
# their output cached once (python -m datasets.strip_features data/strip.h5 --blocks 4: 512 x 14 x 14
# float16 a frame), so each step runs only block 5 and the dense layers (Adam: dense layers 1e-5, block 5
# 1e-4, the fastest option per CPU-hour of the schedule table in docs/fold.md; the output layer
# started at the mean training midline); 4,000 training frames drawn afresh an epoch, 40 epochs;
# pool5 standardised per channel by the statistics of training frames (feature_norm=standardize: HED's
# pool5, std ~35 and all >= 0, kills the dense ReLUs raw or only scaled); bf16 autocast. Measured
# options: docs/fold.md, "Training FoldNet at 224 px on 2 cores". data.protocol=frame trains the
# frame protocol's model (5,712 random test frames). Test: the whole net from the pixels.
defaults:
  - override /data: strip
  - override /model: foldnet
run_name: foldnet_hed_cached
data:
  features: ${data.path}.hed-block4-224px.features.h5
  batch_size: 32
  frames_per_epoch: 4000
  val_frames: 1000
model:
  net:
    pretrained: hed
    input_size: 224
  frozen_blocks: 4
  lr: 1.0e-5              # 1e-4 diverged on the 25,088-input dense layer (docs/fold.md)
  conv_lr: 1.0e-4         # block 5 (python bench/foldnet_schedule.py: 32.1 mm against 35.0 at 1e-5 after 7 min)
  feature_norm: standardize
  head_init: mean_shape
trainer:
  max_epochs: 40
  precision: bf16-mixed
