_target_: lightning.Trainer
accelerator: cpu
devices: 1
max_epochs: 10
deterministic: ${deterministic}
log_every_n_steps: 20
default_root_dir: ${output_dir}
enable_progress_bar: true
max_steps: -1             # Lightning's defaults, listed so that they can be overridden without +
limit_train_batches: null
limit_val_batches: null
precision: 32-true        # bf16-mixed: bf16 autocast (FoldNet on CPU)
