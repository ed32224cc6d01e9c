# Windows of 32 steps from the simulator's indoor (office-like) episodes.
defaults:
  - episode_windows_schema
  - _self_
root: ${paths.data_dir}/indoor
window: 32
batch_size: 8
image_size: 64
egomotion: measured
