# @package _global_
# Stage 3: the Place Unit with the triplet loss of Eq. 3 on maze views with digit decals.
# esm-lit fit experiment=pretrain_pu run_name=main
# Triplets: positives within 1 m whose heading is within 45 deg of the anchor's (views that share the 90 deg field
# of view), negatives 1.5-4 m away (the wrong places the loop-closure gate lets through), another decal in digit
# worlds. docs/notes/2026-12-triplet-study.md has the comparison with heading-free positives and far negatives.
defaults:
  - override /data: triplets
  - override /model: pu
experiment_name: pretrain_pu
optimized_metric: val/loss
data:
  r_pos: 1.0
  r_neg: 1.5
  max_heading_deg: 45.0
  hard_negatives: true
  hard_band: 2.5
  batch_size: 32
model:
  lr: 1.0e-3
trainer:
  max_epochs: 15
