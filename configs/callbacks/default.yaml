model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${output_dir}/checkpoints
  filename: best            # top-1 by val/loss: checkpoints/best.ckpt
  monitor: val/loss
  mode: min
  save_top_k: 1
  save_last: true
epoch_line:                 # one line per epoch when trainer.enable_progress_bar=false
  _target_: models.lit_base.EpochLine
