# Place-Unit triplets from Doom episodes: positives within r_pos metres, negatives beyond r_neg (Doom levels carry
# no digit decals, so place labels are all -1 and digits_negative has nothing to use).
defaults:
  - triplets_schema
  - _self_
root: ${paths.data_dir}/vizdoom
r_pos: 1.0
r_neg: 3.0
batch_size: 32
digits_negative: false
hard_negatives: false
hard_band: 2.0
max_heading_deg: 45
hard_fraction: 1.0
augment: false
n_negatives: 1
image_size: 64
