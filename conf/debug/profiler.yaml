# @package _global_
# Lightning's simple profiler over one short epoch; the report lands in the run folder.
trainer:
  profiler:
    _target_: lightning.pytorch.profilers.SimpleProfiler
    dirpath: ${paths.output_dir}
    filename: profile
  max_epochs: 1
  limit_train_batches: 20
  limit_val_batches: 5
