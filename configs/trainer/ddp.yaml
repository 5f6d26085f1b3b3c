# Multi-GPU on one node: python train.py experiment=... trainer=ddp trainer.devices=4
defaults:
  - gpu
strategy: ddp
devices: -1
sync_batchnorm: false
use_distributed_sampler: true
