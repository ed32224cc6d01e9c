# @package _global_
# Stage 5: the composite ESMN from the pretrained BVU, PU and corrector, fine-tuned for one epoch (Sec. III-F).
# esm-lit fit experiment=finetune_esmn run_name=main model.bvu_ckpt=... model.pu_ckpt=... model.corrector_ckpt=...
# The architecture follows the checkpoints (conf/model/esmn.yaml). Validation on the val route logs
# val/global_map_cor|mse|mi (paper-exact, final global map) and val/lc_ap (loop-closure AP, Figure 6's labels);
# the best checkpoint is the one with the highest val/global_map_cor.
defaults:
  - override /data: long
  - override /model: esmn
experiment_name: finetune_esmn
optimized_metric: val/global_map_cor
optimized_mode: max
data:
  train_split: train
  split: val
trainer:
  max_epochs: 1
