# @package _global_
# Minutes on a laptop CPU: a small recurrent BVU on a small maze dataset, CSV logs.
# esm-lit generate dataset=quick out_dir=data/quickstart && esm-lit fit experiment=quickstart
defaults:
  - override /data: maze
  - override /model: bvu_recurrent
  - override /trainer: cpu
  - override /logger: csv
experiment_name: quickstart
run_name: quickstart
data:
  root: ${paths.data_dir}/quickstart
  window: 16
  batch_size: 4
  image_size: 32
  egomotion: "true"
model:
  mapper: small
  map_size: 32
  tbptt_k: 8
trainer:
  max_epochs: 3
callbacks:
  last_checkpoint:
    every_n_train_steps: 20
