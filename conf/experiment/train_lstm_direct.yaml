# @package _global_
# Table I baseline: LSTM Direct on the long training episodes, GT egocentric global map at the true pose.
# esm-lit fit experiment=train_lstm_direct run_name=main model.bvu_ckpt=logs/train_bvu/main/checkpoints/last.ckpt
defaults:
  - override /data: long
  - override /model: lstm_direct
experiment_name: train_lstm_direct
optimized_metric: val/loss
data:
  train_split: train
  split: val
trainer:
  max_epochs: 10
