# @package _global_
# esm-lit reproduce preset=quick [out_dir=PATH] [key=value ...]: the whole paper on a 2-core CPU (small data, few
# epochs, 32x32 frames for the CNNs). Schema: src/esm_lit/reproduce/config.py (ReproduceConfig).
defaults:
  - reproduce_schema
  - _self_

name: quick
image_size: 32
seed: 0
datasets:                # esm-lit generate overrides (out_dir, workers and dataset.seed are added)
  maze:
    - dataset=quick
    - dataset.worlds=[maze1,maze2,maze3,maze4,maze5,maze6,maze7,maze8]
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=2
    - dataset.steps=320
  indoor:
    - dataset=quick
    - dataset.worlds=[indoor1,indoor2,indoor3,indoor4,indoor5,indoor6]
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=1
    - dataset.steps=256
  maze_digits:
    - dataset=loop_closure
    - dataset.loop_closure_worlds=[maze1_digits,maze2_digits,maze3_digits,maze4_digits,maze5_digits,maze6_digits,maze7_digits,maze8_digits]
    - dataset.loop_closure_episodes=3
    - dataset.loop_closure_steps=512
  maze_long:
    - dataset=long
    - dataset.worlds=[]
    - dataset.loop_closure_worlds=[maze1_digits,maze2_digits,maze5_digits,maze6_digits]
    - dataset.loop_closure_episodes=2
    - dataset.loop_closure_steps=1600
    - dataset.maps.window_stride=0
stages:                  # extra esm-lit fit overrides per training stage
  pretrain_bvu: [trainer.max_epochs=6, data.batch_size=64, model.mapper=small]
  pretrain_biclassi: [trainer.max_epochs=6, data.batch_size=64, model.mapper=biclassi]
  train_bvu: [trainer.max_epochs=3, data.batch_size=8, model.mapper=small, model.tbptt_k=8]
  pretrain_pu: [trainer.max_epochs=8, data.batch_size=32, model.place_net=small]
  pretrain_corrector: [trainer.max_epochs=2]
  finetune_esmn: [trainer.max_epochs=1, trainer.num_sanity_val_steps=0]  # settings from the checkpoints
  train_lstm_direct: [trainer.max_epochs=3, trainer.num_sanity_val_steps=0]
  train_cnn3d_direct: [trainer.max_epochs=3, trainer.num_sanity_val_steps=0]
evals:                   # extra esm-lit evaluate overrides per evaluation stage
  video: [max_steps=300]
  planner: [max_steps=448, n_goals=10, max_episodes=1]   # the first route up to Table I's first t
sweeps:                  # 3 fits of 24 steps (batch 4) from the pretrained mapper; 4 validations on one route
  lambda_values: [0.25, 0.5, 0.75]
  lambda_overrides: [trainer.max_epochs=1, data.batch_size=4, ++trainer.limit_train_batches=24,
                     ++trainer.limit_val_batches=8]
  radius_values: [1.5, "${esm_lit.authors_radius_m:}"]
  recent_windows: [40, 160]
  mask_overrides: [++trainer.limit_val_batches=1]
