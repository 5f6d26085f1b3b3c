# python export.py ckpt=PATH out=DIR
ckpt: ???
out: ???
opset: 17

hydra:
  output_subdir: null
  run:
    dir: .
defaults:
  - _self_
  - override hydra/job_logging: stdout
