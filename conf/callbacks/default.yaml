# best checkpoint by ${optimized_metric}, last.ckpt every N steps and every epoch (resume), progress bar, LR monitor,
# and the RNG states in every checkpoint (bit-exact resume on the CPU).
defaults:
  - model_checkpoint
  - last_checkpoint
  - progress_bar
  - lr_monitor
  - rng_state
  - _self_
