# @package _global_
# Ours, for a 2-core CPU: the same network at 112 px input (flatten 512 x 3 x 3), bf16 autocast,
# 2,000 training frames drawn afresh per epoch (frames of one trajectory are highly correlated),
# validated on a fixed random 1,000 of the validation frames, 60 epochs (120,000 image
# visits, 6.6 passes over the 18,072 training frames: about 70 minutes on 2 cores). Kaiming init, as
# its measured run (docs/fold.md); model.net.pretrained=hed starts from HED's VGG-16 as experiment=foldnet.
defaults:
  - override /data: strip
  - override /model: foldnet
run_name: foldnet_cpu
data:
  frames_per_epoch: 2000
  val_frames: 1000
model:
  net:
    pretrained: null
    input_size: 112
trainer:
  max_epochs: 60
  precision: bf16-mixed
