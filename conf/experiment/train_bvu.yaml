# @package _global_
# Stage 2: the recurrent BVU (Eq. 1, gated merge by default; model.merge=tanh for Eq. 2) over 32-step windows,
# from the pretrained mapper (pretrained with the same merge). model.lam: the merge's lambda (unset: its default,
# 0.5). The best checkpoint is the one with the highest val/map_cor (paper-exact correlation of the t = 32 map).
# esm-lit fit experiment=train_bvu run_name=main model.init_from=logs/pretrain_bvu/main/checkpoints/last.ckpt
# Figure 5 of its checkpoint: esm-lit test experiment=fig5_mazes ckpt_path=logs/train_bvu/main/checkpoints/last.ckpt
defaults:
  - override /data: maze
  - override /model: bvu_recurrent
experiment_name: train_bvu
optimized_metric: val/map_cor
optimized_mode: max
data:
  window: 32
  batch_size: 8
  egomotion: "true"
model:
  tbptt_k: 8
  init_from: null
trainer:
  max_epochs: 20
