# @package _global_
# Stage 2: the recurrent BVU (Eq. 1, gated merge by default; model.merge=tanh for Eq. 2 with lambda = 0.5) over
# 32-step windows, from the pretrained mapper (pretrained with the same merge).
# esm-lit fit experiment=train_bvu run_name=main model.init_from=logs/pretrain_bvu/main/checkpoints/last.ckpt
defaults:
  - override /data: maze
  - override /model: bvu_recurrent
experiment_name: train_bvu
optimized_metric: val/loss
data:
  window: 32
  batch_size: 8
  egomotion: "true"
model:
  lam: 0.5
  tbptt_k: 8
  init_from: null
trainer:
  max_epochs: 20
