# python train.py experiment=hangnet_classification|hangnet_regression|hangnet_trajectory [overrides]
defaults:
  - train_schema
  - data: hanging
  - model: hangnet_classification
  - trainer: cpu
  - callbacks: default
  - logger: tensorboard
  - _self_
  - experiment: null
  - override hydra/job_logging: stdout

run_name: hangnet_classification
output_dir: runs/${run_name}
seed: 0
deterministic: true     # same metrics for a killed-and-resumed run as for an uninterrupted one
ckpt_path: null         # "last" resumes from ${output_dir}/checkpoints/last.ckpt
target_step: 50         # regression: the CoM time step the model predicts (0..50)
test: true              # evaluate the best checkpoint on the test split after fitting

hydra:
  run:
    dir: ${output_dir}
  output_subdir: .hydra
  job:
    chdir: false
