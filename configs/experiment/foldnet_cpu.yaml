# @package _global_
# Ours, for a 2-core CPU: the same network at 112 px input (flatten 512 x 3 x 3), bf16 autocast,
# 2,000 training frames drawn afresh per epoch (frames of one trajectory are highly correlated).
defaults:
  - override /data: strip
  - override /model: foldnet
run_name: foldnet_cpu
data:
  frames_per_epoch: 2000
model:
  net:
    input_size: 112
trainer:
  max_epochs: 20
  precision: bf16-mixed
