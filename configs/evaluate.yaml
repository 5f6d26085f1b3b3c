# python evaluate.py [task=hang] classifier=CKPT trajectory=CKPT regression='{10: CKPT}'   -> reports/hang/
# python evaluate.py task=unfold [unfold.trials_7_3=5 unfold.trials_7_4=20 unfold.workers=2 ...]  -> reports/unfold/
# python evaluate.py task=iron [iron.max_iterations=3 iron.controller.target_force=-8 ...]         -> reports/iron/
# python evaluate.py task=fold foldnet=CKPT                                                         -> reports/fold/
# python evaluate.py task=fold_control [policy=FILE state=ground_truth|petrik|foldnet] episodes=50  -> reports/fold_control/
# Every key is typed by the task's schema (evaluation/<task>/config.py): `python evaluate.py task=unfold --cfg job`
# prints them all with their defaults.
defaults:
  - task: hang
  - _self_
  - override hydra/job_logging: stdout

hydra:
  help:
    app_name: evaluate
    template: |-
      python evaluate.py: replay a task in simulation and write its report (reports/<name>/index.html).

        python evaluate.py task=hang classifier=CKPT trajectory=CKPT data_file=data/hanging.h5
        python evaluate.py task=unfold [unfold.workers=2 unfold.trials_7_3=5 unfold.trials_7_4=20 ...]
        python evaluate.py task=iron [iron.max_iterations=3 iron.scene.engine=pybullet ...]
        python evaluate.py task=fold foldnet=CKPT
        python evaluate.py task=fold_control [policy=FILE state=ground_truth|petrik|foldnet episodes=50]

      Options every task has:
        task=hang|unfold|iron|fold|fold_control
        name=NAME                  the report's folder under reports/ (default: the task)
        out=DIR                    the folder itself (default reports/<name>)
        seed=S                     the trials' seed (default 0)
        label=TEXT                 the banner on the report
        resume=same|any|rerun      rows of another code revision: same refuses them; any joins them after a spot
                                   rerun (spot_rerun=N rows per revision) gives the same rows; rerun runs them again.
                                   Rows of another row config (world, controller, policy, limits) are always refused.

      The task's own keys with their defaults: python evaluate.py task=TASK --cfg job
      (typed by evaluation/<task>/config.py). A killed run resumes on rerun.

      Hydra: --cfg job (print the composed config), -m (multirun), --info, --hydra-help (all of Hydra's flags)
  output_subdir: null
  run:
    dir: .
