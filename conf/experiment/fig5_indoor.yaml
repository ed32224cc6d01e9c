# @package _global_
# Figure 5 (blue): local maps over 32 steps in the indoor test areas.
# esm-lit test experiment=fig5_indoor ckpt_path=logs/train_bvu/indoor/checkpoints/last.ckpt
defaults:
  - override /data: indoor
  - override /model: bvu_recurrent
experiment_name: fig5_indoor
task: test
data:
  window: 32
  batch_size: 8
  egomotion: "true"
