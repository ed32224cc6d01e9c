# @package _global_
# Stage 1: the BVU mapper per frame against the current-step GT local map (paper Sec. III-F).
# esm-lit fit experiment=pretrain_bvu run_name=main
defaults:
  - override /data: maze
  - override /model: bvu_per_frame
experiment_name: pretrain_bvu
optimized_metric: val/loss
data:
  window: 1
  batch_size: 64
  egomotion: "true"
model:
  mapper: paper
  lr: 2.0e-3
trainer:
  max_epochs: 20
