# Place-Unit triplets from the maze episodes with digit decals.
defaults:
  - triplets_schema
  - _self_
root: ${paths.data_dir}/maze_digits
r_pos: 1.0
r_neg: 3.0
batch_size: 32
digits_negative: true
image_size: 64
