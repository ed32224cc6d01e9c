# Place-Unit triplets from the maze episodes with digit decals.
defaults:
  - triplets_schema
  - _self_
root: ${paths.data_dir}/maze_digits
r_pos: 1.0
r_neg: 3.0
batch_size: 32
digits_negative: true
hard_negatives: false
hard_band: 2.0
max_heading_deg: null   # positives at any heading (paper); experiment=pretrain_pu uses 45 (shared field of view)
hard_fraction: 1.0
augment: false
n_negatives: 1
image_size: 64
