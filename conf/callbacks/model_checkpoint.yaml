model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "best-epoch{epoch:03d}-step{step:07d}"
  monitor: ${optimized_metric}
  mode: ${optimized_mode}
  save_top_k: 1
  save_last: false
  auto_insert_metric_name: false
  save_weights_only: false
