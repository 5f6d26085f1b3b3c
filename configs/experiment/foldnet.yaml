# @package _global_
# Thesis 6.4.2: FoldNet (VGG-16 convs + 1024 + 723) on 224 x 224 RGB, MSE on the 723 numbers, Adam.
# The thesis gives no epoch count; ours: 20 passes over the training frames, the best val/loss kept
# (a GPU run: trainer=gpu). Transfer learning as the thesis: model.net.pretrained=PATH (a torchvision
# VGG-16 state_dict on disk); without it the run is Kaiming-initialised and says so.
defaults:
  - override /data: strip
  - override /model: foldnet
run_name: foldnet
trainer:
  max_epochs: 20
