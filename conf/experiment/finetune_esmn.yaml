# @package _global_
# Stage 5: the composite ESMN from the pretrained BVU, PU and corrector, fine-tuned for one epoch (Sec. III-F).
# esm-lit fit experiment=finetune_esmn run_name=main model.bvu_ckpt=... model.pu_ckpt=... model.corrector_ckpt=...
defaults:
  - override /data: long
  - override /model: esmn
experiment_name: finetune_esmn
optimized_metric: val/loss
data:
  train_split: train
  split: val
trainer:
  max_epochs: 1
