# @package _global_
# Stage 4: the map corrector on long training episodes with perturbed egomotion (paper Sec. IV-C).
# esm-lit fit experiment=pretrain_corrector run_name=main
defaults:
  - override /data: long
  - override /model: corrector
experiment_name: pretrain_corrector
optimized_metric: val/loss
data:
  train_split: train
  split: val
trainer:
  max_epochs: 10
