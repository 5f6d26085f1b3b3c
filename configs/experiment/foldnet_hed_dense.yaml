# @package _global_
# Ours, for 2 CPU cores at the thesis's 224 px: FoldNet from HED's VGG-16 with all 13 convolutions
# frozen and their pool5 output cached once (python -m datasets.strip_features data/strip.h5 --blocks 5:
# 512 x 7 x 7 float16 a frame), so each step runs only the two dense layers (about 50x fewer
# multiply-adds a frame than block 5 + dense, 26 M against 1.41 G, from the layer sizes); every training frame
# each epoch; otherwise as experiment=foldnet_hed_cached (Adam 1e-5, pool5 standardised per channel,
# output layer started at the mean training midline, bf16 autocast). data.protocol=frame trains the
# frame protocol's model. Test: the whole net from the pixels.
defaults:
  - foldnet_hed_cached
  - _self_
run_name: foldnet_hed_dense
data:
  features: ${data.path}.hed-block5-224px.features.h5
  frames_per_epoch: null
model:
  frozen_blocks: 5
trainer:
  max_epochs: 40
