# The authors' released maze data (Data/world<N> + pose files), converted once into esm_lit episodes under
# cache_dir, then served as 32-step windows at the authors' window starts. Usage: data=authors data.root=RELEASE
# Maps use the authors' geometry (32 cells over 15.36 m); see docs/real_data.md.
_target_: data_modules.authors.AuthorsDataModule
root: ???                                   # the release folder: Data/world<N>/, pose/ (or record/)
cache_dir: ${paths.data_dir}/authors_episodes
worlds:                                     # world numbers per split (one split per world)
  train: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]
  val: [15]
  test: [16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27]
stored_image_size: [120, 160]               # (H, W) of the stored frames
map_size: 32
map_extent_m: 15.36
truncate: false                             # true: accept a release whose last map windows are missing
window: 32
batch_size: 8
num_workers: 0
seed: 0
image_size: 64
egomotion: measured
