# python evaluate.py [task=hanging] [name=...] data_file=... classifier=CKPT trajectory=CKPT regression='{10: CKPT, 25: CKPT}'
defaults:
  - _self_
  - override hydra/job_logging: stdout

task: hanging
name: hanging
out: reports/${name}
data_file: data/hanging.h5
classifier: runs/hangnet_classification/checkpoints/best.ckpt
trajectory: null
regression: {}
subset: 200           # the table 7.2 subset of the test split
seed: 0
label: "thesis experiment: full dataset, thesis training settings"
release:
  episodes: 20
  candidates: 5

hydra:
  output_subdir: null
  run:
    dir: .
