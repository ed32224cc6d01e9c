# Windows of 32 steps from the simulator's maze episodes (mazes 1-5 train/val, 6-8 test).
defaults:
  - episode_windows_schema
  - _self_
root: ${paths.data_dir}/maze
window: 32
batch_size: 8
image_size: 64
egomotion: measured
