# SLURM: python -m synth -m hydra/launcher=slurm job='range(0,100)' num_jobs=100 merge=false ...
# then: python -m synth.merge OUT.h5. Edit partition/time for your cluster.
defaults:
  - submitit_slurm

timeout_min: 120
cpus_per_task: 1
mem_gb: 4
tasks_per_node: 1
nodes: 1
partition: null
array_parallelism: 256
