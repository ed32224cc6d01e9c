# Whole Doom test episodes (batch size 1) for the composite ESMN and the global-map evaluation. The held-out set
# (esm-lit generate dataset=vizdoom_heldout) is read once at the end: data.root=${paths.data_dir}/vizdoom_heldout.
defaults:
  - long_episodes_schema
  - _self_
root: ${paths.data_dir}/vizdoom
split: test
image_size: 64
