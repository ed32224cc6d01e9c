# Windows of 32 steps from Doom episodes (esm-lit generate dataset=vizdoom; freedoom2 MAP01-20 train, MAP21-24 val,
# MAP25-32 test). Recurrent BVU and the ESMN fine-tune as it is; per-frame BVU: data.window=1.
# Long episodes: data=vizdoom_long; Place-Unit triplets: data=vizdoom_triplets.
defaults:
  - episode_windows_schema
  - _self_
root: ${paths.data_dir}/vizdoom
window: 32
batch_size: 8
image_size: 64
egomotion: measured
