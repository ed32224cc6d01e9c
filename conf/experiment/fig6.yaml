# @package _global_
# Figure 6: loop-closure detection (precision/recall) with 15 % egomotion noise in the test mazes.
# esm-lit test experiment=fig6 ckpt_path=logs/finetune_esmn/main/checkpoints/last.ckpt
defaults:
  - override /data: long
  - override /model: esmn
experiment_name: fig6
task: test
data:
  root: ${paths.data_dir}/maze_digits
  split: test
