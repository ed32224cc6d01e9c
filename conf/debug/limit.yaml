# @package _global_
# Two short epochs.
trainer:
  max_epochs: 2
  limit_train_batches: 3
  limit_val_batches: 2
  limit_test_batches: 2
  limit_predict_batches: 2
  num_sanity_val_steps: 0
