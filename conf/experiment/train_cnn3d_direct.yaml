# @package _global_
# Table I baseline: the feed-forward 3D-CNN (one frame every 15 steps) on the long training episodes.
# esm-lit fit experiment=train_cnn3d_direct run_name=main
defaults:
  - override /data: long
  - override /model: cnn3d_direct
experiment_name: train_cnn3d_direct
optimized_metric: val/loss
data:
  train_split: train
  split: val
trainer:
  max_epochs: 10
