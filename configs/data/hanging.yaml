defaults:
  - hanging_schema
  - _self_

_target_: datasets.hanging_datamodule.HangingDataModule
path: data/hanging.h5
batch_size: 32
num_workers: 1           # 2-core machines: more workers steal the cores from training (bench)
seed: ${seed}
limit_train: null
