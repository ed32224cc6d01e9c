# Data-parallel over all GPUs of each node (set num_nodes for several nodes; SLURM: docs/experiments.md).
defaults:
  - default
strategy: ddp
accelerator: gpu
devices: -1
num_nodes: 1
sync_batchnorm: true
use_distributed_sampler: true
