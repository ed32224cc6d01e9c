# @package _global_
# esm-lit reproduce preset=smoke [out_dir=PATH]: every stage on tiny data in minutes, for the end-to-end test
# (tests/reproduce; the numbers are meaningless). Schema: src/esm_lit/reproduce/config.py (ReproduceConfig).
defaults:
  - reproduce_schema
  - _self_

name: smoke
image_size: 16
seed: 0
extra_seeds: [1]         # a second training seed: the multi-seed path and the report's spread section
seed_evals:
  fig6: ["methods=[PU]"]
  fig6_fresh: ["methods=[PU]"]
  table1: [posegraph=false]
datasets:                # esm-lit generate overrides (out_dir, workers and dataset.seed are added)
  maze:                  # the training mix: mazes and an office floor
    - dataset=quick
    - dataset.worlds=[maze1,maze5,maze6,indoor1]
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=1
    - dataset.steps=64
    - dataset.sensor.image_size=[32,32]
  indoor:
    - dataset=quick
    - dataset.worlds=[indoor5]
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=1
    - dataset.steps=64
    - dataset.sensor.image_size=[32,32]
  fresh:
    - dataset=quick
    - "dataset.worlds=['maze:seed=9101','indoor:seed=9201']"
    - "dataset.splits.test=['maze:seed=9101','indoor:seed=9201']"
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=1
    - dataset.steps=64
    - dataset.sensor.image_size=[32,32]
  fresh_digits:
    - dataset=loop_closure
    - "dataset.loop_closure_worlds=['maze:seed=9102,digits=true']"
    - "dataset.splits.test=['maze:seed=9102,digits=true']"
    - dataset.loop_closure_episodes=1
    - dataset.loop_closure_steps=256
    - dataset.sensor.image_size=[32,32]
  maze_digits:
    - dataset=loop_closure
    - dataset.loop_closure_worlds=[maze1_digits,maze5_digits,maze6_digits]
    - dataset.loop_closure_episodes=1
    - dataset.loop_closure_steps=256
    - dataset.sensor.image_size=[32,32]
  maze_long:
    - dataset=long
    - dataset.worlds=[]
    - dataset.loop_closure_worlds=[maze1_digits,maze5_digits,maze6_digits]
    - dataset.loop_closure_episodes=1
    - dataset.loop_closure_steps=160
    - dataset.maps.window_stride=0
    - dataset.maps.global_steps=[64,160]
    - dataset.sensor.image_size=[32,32]
  doom:                  # one Doom level per split
    - dataset=vizdoom
    - "dataset.levels=[freedoom2.wad:MAP01,freedoom2.wad:MAP23,freedoom2.wad:MAP30]"
    - dataset.episodes_per_world=1
    - dataset.steps=96
    - dataset.sensor.image_size=[32,32]
  doom_long:
    - dataset=vizdoom
    - "dataset.levels=[freedoom2.wad:MAP30]"
    - dataset.episodes_per_world=1
    - dataset.steps=128
    - dataset.maps.window_stride=0
    - "dataset.maps.global_steps=[64,120]"
    - dataset.sensor.image_size=[32,32]
  doom_heldout:
    - dataset=vizdoom_heldout
    - "dataset.levels=[freedoom1.wad:E1M1]"
    - dataset.episodes_per_world=1
    - dataset.steps=64
    - dataset.sensor.image_size=[32,32]
stages:                  # extra esm-lit fit overrides per training stage
  pretrain_bvu: [trainer.max_epochs=1, data.batch_size=32, model.mapper=small]
  pretrain_biclassi: [trainer.max_epochs=1, data.batch_size=32, model.mapper=biclassi]
  train_bvu: [trainer.max_epochs=1, data.batch_size=4, model.mapper=small, model.tbptt_k=8]
  pretrain_pu: [trainer.max_epochs=1, data.batch_size=16, model.place_net=small]
  pretrain_corrector: [trainer.max_epochs=1]
  finetune_esmn: [trainer.max_epochs=1, trainer.num_sanity_val_steps=0]  # settings from the checkpoints
  train_lstm_direct: [trainer.max_epochs=1, trainer.num_sanity_val_steps=0]
  train_cnn3d_direct: [trainer.max_epochs=1, trainer.num_sanity_val_steps=0]
  pretrain_bvu_doom: [trainer.max_epochs=1, data.batch_size=32, model.mapper=small]
  pretrain_biclassi_doom: [trainer.max_epochs=1, data.batch_size=32, model.mapper=biclassi]
  pretrain_bvu_sim_doom: [trainer.max_epochs=1, data.batch_size=32, model.mapper=small]
evals:                   # extra esm-lit evaluate overrides per evaluation stage
  table1: ["t_values=[64,160]"]
  fig6: [bow_words=16]
  fig6_fresh: [bow_words=16]
  video: [max_steps=40]
  planner: [max_steps=40, n_goals=5]
  doom_table1: ["t_values=[64,120]", posegraph=false]   # the pose-graph row: eval_table1 and the quick preset
  doom_fig6: [bow_words=16]
sweeps:
  lambda_values: [0.25, 0.75]
  lambda_overrides: [trainer.max_epochs=1, ++trainer.limit_train_batches=2, ++trainer.limit_val_batches=2]
  radius_values: [1.0, "${esm_lit.authors_radius_m:}"]
  recent_windows: [20, 80]
  mask_overrides: [++trainer.limit_val_batches=1]
