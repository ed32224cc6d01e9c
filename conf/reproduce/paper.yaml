# @package _global_
# esm-lit reproduce preset=paper [out_dir=PATH] [key=value ...]: the full-size run for a GPU (the paper's 64x64
# inputs, long trainings, t = 448 and 1,580). Schema: src/esm_lit/reproduce/config.py (ReproduceConfig).
defaults:
  - reproduce_schema
  - _self_

name: paper
image_size: 64
seed: 0
datasets:                # esm-lit generate overrides (out_dir, workers and dataset.seed are added)
  maze:
    - dataset=paper
    - dataset.worlds=[maze1,maze2,maze3,maze4,maze5,maze6,maze7,maze8]
    - dataset.loop_closure_worlds=[]
  indoor:
    - dataset=paper
    - dataset.worlds=[indoor1,indoor2,indoor3,indoor4,indoor5,indoor6]
    - dataset.loop_closure_worlds=[]
  maze_digits:
    - dataset=loop_closure
    - dataset.loop_closure_worlds=[maze1_digits,maze2_digits,maze3_digits,maze4_digits,maze5_digits,maze6_digits,maze7_digits,maze8_digits]
    - dataset.loop_closure_episodes=4
  maze_long:
    - dataset=long
    - dataset.worlds=[]
    - dataset.loop_closure_worlds=[maze1_digits,maze2_digits,maze5_digits,maze6_digits]
    - dataset.loop_closure_episodes=2
    - dataset.loop_closure_steps=2000
stages:                  # extra esm-lit fit overrides per training stage
  pretrain_bvu: [trainer.max_epochs=30, model.mapper=paper]
  pretrain_biclassi: [trainer.max_epochs=30, model.mapper=biclassi]
  train_bvu: [trainer.max_epochs=20, model.mapper=paper]
  pretrain_pu: [trainer.max_epochs=15, model.place_net=paper]
  pretrain_corrector: [trainer.max_epochs=10]
  finetune_esmn: [trainer.max_epochs=1]  # mapper, merge, place net, corrector from the checkpoints
  train_lstm_direct: [trainer.max_epochs=30]
  train_cnn3d_direct: [trainer.max_epochs=30]
evals:                   # extra esm-lit evaluate overrides per evaluation stage
  video: [max_steps=600]
sweeps:
  lambda_values: [0.1, 0.3, 0.5, 0.7, 0.9]
  lambda_overrides: [trainer.max_epochs=2]
  radius_values: [1.0, 2.0, "${esm_lit.authors_radius_m:}", 4.5, 6.0]
  recent_windows: [20, 40, 80, 160]
  mask_overrides: []
