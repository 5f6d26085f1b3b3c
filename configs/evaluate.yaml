# python evaluate.py [task=hanging] [name=...] data_file=... classifier=CKPT trajectory=CKPT regression='{10: CKPT, 25: CKPT}'
# python evaluate.py task=unfold [unfold.trials_7_3=5 unfold.trials_7_4=20 unfold.workers=2 ...]
defaults:
  - _self_
  - override hydra/job_logging: stdout

task: hanging         # hanging | unfold | iron
name: null            # default: the task's report name (hanging, unfolding)
out: null             # default: reports/${name}
data_file: data/hanging.h5
classifier: runs/hangnet_classification/checkpoints/best.ckpt
trajectory: null
regression: null      # {STEP: CKPT, ...} per-step regression models
subset: 200           # the table 7.2 subset of the test split
seed: 0
label: null          # default per task
release:
  episodes: 20
  candidates: 5

hydra:
  output_subdir: null
  run:
    dir: .

# task=unfold (thesis 7.2, evaluation/unfolding.py)
unfold:
  categories: [skirt, jacket, pants, polo, robe, hoodie]
  trials_7_3: 5        # per category, both variants (thesis table 7.3)
  trials_7_4: 20       # per category, 3D variant (thesis table 7.4; trials 0-4 are 7.3's)
  variants: [colour, 3d]
  methods: [thesis, ours]   # watershed + bumpiness; threshold clustering + steps rule (evaluation/unfolding.py)
  workers: 2
  overlays: true
  run_missing: true    # false: report only the trials already in trials.jsonl (a partial run)
  scene: {}            # synth.unfolding.SceneConfig overrides, e.g. {max_edge: 0.04}

# task=iron (thesis 7.3, evaluation/ironing.py)
iron:
  perception_trials: 10   # table 7.5 (half one wrinkle, half two)
  calibration_trials: 10  # separate trials that calibrate the WiLD band and the RSD threshold
  ironing_trials: 5       # table 7.6 / figure 7.10
  max_iterations: 3       # ironing passes per trial
  ironing_bands: [thesis, calibrated]   # WiLD band of the ironing plans: (0.4, 0.95), and the one calibrated (same scenes)
  workers: 2
  scene: {}               # synth.ironing.IroningSceneConfig overrides
  controller: {approach_height: 0.03}   # pipelines.iron.ControllerConfig overrides (thesis: -20 N, K_f 0.005)
