# @package _global_
# Figure 5 (red): local maps over 32 steps in the test mazes, MSE / correlation / MI against the GT at t = 32.
# esm-lit test experiment=fig5_mazes ckpt_path=logs/train_bvu/main/checkpoints/last.ckpt
defaults:
  - override /data: maze
  - override /model: bvu_recurrent
experiment_name: fig5_mazes
task: test
data:
  window: 32
  batch_size: 8
  egomotion: "true"
