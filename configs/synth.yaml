# python -m synth dataset=hanging num_examples=N seed=S out=FILE.h5 workers=K
# python -m synth dataset=strip num_trajectories=T seed=S out=FILE.h5 workers=K [backgrounds_dir=DIR]
# Typed by synth.config.SynthConfig; see README "Synthesis".
defaults:
  - synth_schema
  - dataset: hanging
  - _self_
  - override hydra/job_logging: stdout
  - override hydra/launcher: joblib   # multirun: one job per core; slurm: hydra/launcher=slurm

preset: thesis        # thesis | randomized
num_examples: 100     # hanging
num_trajectories: 4   # strip (251 frames each)
seed: 0
out: data/${dataset.name}.h5   # data/hanging.h5, data/strip.h5
shard_size: null      # items per shard; null: the scene default (hanging 50, strip 2)
backgrounds_dir: null # strip: a folder of background pictures (else procedural ones)
workers: 1
overwrite: false
job: -1               # multirun: job index in [0, num_jobs); -1 renders every shard
num_jobs: 1
merge: true
progress: true

hydra:
  output_subdir: null
  run:
    dir: .
  sweep:
    dir: ${out}.logs/multirun
    subdir: ${hydra.job.num}
