# 2D3DS trajectories (area_N/data/{rgb,depth,pose}; area_N/sequences/*.txt when present, else one per camera
# location in frame-index order), converted once into esm_lit
# episodes with depth-derived laser GT. Paper splits: areas 1, 2, 3, 4, 6 train, area 5 test.
# Usage: data=twod3ds data.root=FOLDER_WITH_AREAS ; see docs/real_data.md.
_target_: data_modules.twod3ds.TwoD3DSDataModule
root: ???                                   # folder holding area_1/, area_2/, ...
cache_dir: ${paths.data_dir}/twod3ds_episodes
areas:
  train: [area_1, area_2, area_3, area_4, area_6]
  test: [area_5a, area_5b]
stored_image_size: [120, 160]
map_size: 32
map_extent_m: 7.68
accum_window: 32
window_stride: 10                           # a fixed 32-step window starts every 10 frames
band_m: [-1.0, 0.3]                         # obstacle heights relative to the camera centre, metres
n_rays: 181                                 # bins of the depth-derived scan over the horizontal FOV
max_range: 8.0                              # metres
window: 32
batch_size: 8
num_workers: 0
seed: 0
image_size: 64
egomotion: measured
