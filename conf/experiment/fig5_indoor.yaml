# @package _global_
# Figure 5 (blue): local maps over 32 steps in the indoor test areas: the paper's MSE / correlation / MI of the
# window's final (t = 32) map against its GT, logged as test/map_mse, test/map_cor, test/map_mi (test/map_count
# windows), the numbers `esm-lit evaluate fig5` gives for the same checkpoint on the same windows (test split, all
# stored 32-step windows, true egomotion, empty initial map).
# The model is train_bvu's (model: bvu_recurrent, its defaults: mapper paper, merge gated, image_size
# ${data.image_size} = 64, map_size 32), so a default train_bvu checkpoint loads as it is; for a run trained
# with other settings give the same overrides (the quick preset: model.mapper=small data.image_size=32).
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
