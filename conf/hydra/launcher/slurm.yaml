# Slurm through submitit: python train.py -m hydra/launcher=slurm hydra.launcher.partition=...
defaults:
  - submitit_slurm
timeout_min: 240
cpus_per_task: 2
tasks_per_node: 1
mem_gb: 8
nodes: 1
