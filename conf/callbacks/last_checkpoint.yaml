last_checkpoint:
  _target_: esm_lit.run.callbacks.PeriodicLastCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  every_n_train_steps: 200
