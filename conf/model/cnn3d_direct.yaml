# 3D-CNN direct (Table I baseline): one frame every 15 steps (n_frames of them) -> egocentric global map.
defaults:
  - cnn3d_direct_schema
  - _self_
n_frames: 32
frame_every: 15
image_size: ${data.image_size}
out_size: 64
global_extent: 48.0
