# @package _global_
# Stage 3: the Place Unit with the triplet loss of Eq. 3 on maze views with digit decals.
# esm-lit fit experiment=pretrain_pu run_name=main
defaults:
  - override /data: triplets
  - override /model: pu
experiment_name: pretrain_pu
optimized_metric: val/loss
data:
  r_pos: 1.0
  r_neg: 3.0
  batch_size: 32
trainer:
  max_epochs: 15
