_target_: lightning.Trainer
accelerator: cpu
devices: 1
max_epochs: 10
deterministic: ${deterministic}
log_every_n_steps: 20
default_root_dir: ${output_dir}
enable_progress_bar: true
