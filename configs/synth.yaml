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
  help:
    app_name: synth
    template: |-
      python -m synth: render a dataset into one HDF5 file (docs/writer.md; the format: datasets/).

        python -m synth dataset=hanging preset=thesis num_examples=15000 seed=0 out=data/hanging.h5 workers=2
        python -m synth dataset=strip num_trajectories=116 seed=0 out=data/strip.h5 workers=2
        python -m synth -m job='range(0,J)' num_jobs=J merge=false ...   shards through the Hydra launcher,
                                                                            then: python -m synth.merge OUT

      Options (the same seed and options give the same bytes for any workers/job split):
        dataset=hanging|strip      the scene (its own keys: dataset.<key>; list them with --cfg job)
        preset=thesis|randomized   hanging: the thesis's nominal parameters, or domain randomisation
        num_examples=N             hanging: examples to render (default 100)
        num_trajectories=T         strip: trajectories of 251 frames each (default 4)
        seed=S                     the dataset's seed (default 0)
        out=FILE.h5                the file (default data/<dataset>.h5); shards go to FILE.h5.parts/ until the merge
        shard_size=N               items per shard (default: hanging 50, strip 2)
        backgrounds_dir=DIR        strip: folder of background pictures (default: scikit-image's photographs)
        workers=K                  processes (default 1)
        overwrite=true             start afresh (default: a partial run resumes; a file of another config is refused)
        job=J num_jobs=N           multirun: this job renders shards s with s % N == J
        merge=false                leave the shards unmerged (multirun jobs)
        progress=false             no progress bar

      Every key with its default and type: python -m synth --cfg job   (the scene's: synth.config)

      Hydra: --cfg job (print the composed config), -m (multirun), --info, --hydra-help (all of Hydra's flags)
  output_subdir: null
  run:
    dir: .
  sweep:
    dir: ${out}.logs/multirun
    subdir: ${hydra.job.num}
