# @package _global_
# One batch of train/val/test, no checkpoints or loggers: does the pipeline run at all?
defaults:
  - override /logger: none
  - override /callbacks: none
trainer:
  fast_dev_run: true
  accelerator: cpu
  devices: 1
