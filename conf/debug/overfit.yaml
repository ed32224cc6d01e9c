# @package _global_
# Overfit 3 batches: the loss must go towards 0 (a model or target bug shows up here first).
trainer:
  overfit_batches: 3
  max_epochs: 50
  num_sanity_val_steps: 0
