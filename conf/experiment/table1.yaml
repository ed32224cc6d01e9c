# @package _global_
# Table I: global maps of maze 6 at t = 448 and t = 1580 with 15 % egomotion noise (HDU+BVU vs full ESMN).
# esm-lit test experiment=table1 ckpt_path=logs/finetune_esmn/main/checkpoints/last.ckpt
defaults:
  - override /data: long
  - override /model: esmn
experiment_name: table1
task: test
data:
  root: ${paths.data_dir}/maze_long
  split: test
