# Slurm with one GPU per job: python train.py -m hydra/launcher=slurm_gpu device=cuda ...
defaults:
  - submitit_slurm
timeout_min: 240
cpus_per_task: 4
gpus_per_node: 1
tasks_per_node: 1
mem_gb: 16
nodes: 1
