# Whole long test episodes (batch size 1) for the composite ESMN and the global-map evaluation.
defaults:
  - long_episodes_schema
  - _self_
root: ${paths.data_dir}/maze_long
split: test
image_size: 64
