# python -m synth dataset=hanging num_examples=N seed=S out=FILE.h5 workers=K
# python -m synth dataset=strip num_trajectories=T seed=S out=FILE.h5 workers=K [backgrounds_dir=DIR]
# Every top-level default, unit and type is in synth.config.SynthConfig (registered as
# synth_schema); the scenes' are in synth.config.HangingConfig and StripConfig, selected by
# configs/dataset/*.yaml (docs/writer.md). This file holds only the composition and
# Hydra's own settings.
defaults:
  - synth_schema
  - dataset: hanging
  - _self_
  - override hydra/job_logging: stdout
  - override hydra/launcher: joblib   # multirun: one job per core; slurm: hydra/launcher=slurm

hydra:
  output_subdir: null
  run:
    dir: .
  sweep:
    dir: ${out}.logs/multirun
    subdir: ${hydra.job.num}
