# @package _global_
# esm-lit reproduce preset=quick [out_dir=PATH] [key=value ...]: the whole paper on a 2-core CPU (small data, few
# epochs, 32x32 frames for the CNNs). Schema: src/esm_lit/reproduce/config.py (ReproduceConfig).
defaults:
  - reproduce_schema
  - _self_

name: quick
image_size: 32
seed: 0
extra_seeds: [1, 2]      # more training seeds: Figures 5, 6, Table I and their training stages as <stage>@seed<k>
seed_evals:              # extra evaluate overrides of the extra seeds' runs
  fig6: ["methods=[PU]"]        # BoW, pixel-wise and chance do not depend on the training seed
  fig6_fresh: ["methods=[PU]"]
  table1: [posegraph=false]     # the pose-graph row on seed 0 only (why: docs/notes/2026-12-19-spread.md)
datasets:                # esm-lit generate overrides (out_dir, workers and dataset.seed are added)
  maze:                  # the training mix: mazes and the office floors (test mazes 6-8: Figures 4, 5)
    - dataset=quick
    - "dataset.worlds=[maze1,maze2,maze3,maze4,maze5,maze6,maze7,maze8,indoor1,indoor2,indoor3,indoor4,indoor6,'indoor:seed=9301']"
    - "dataset.splits.val=['indoor:seed=9301']"   # an indoor validation floor (choices are made on it, never on test)
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=2
    - dataset.steps=320
  indoor:                # the held-out floor (2D3DS area 5's stand-in): 8 episodes of 8 windows
    - dataset=quick
    - dataset.worlds=[indoor5]
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=8
    - dataset.steps=256
  fresh:                 # fresh held-out worlds from seeds used nowhere else (Figure 5); never tuned on
    - dataset=quick
    - "dataset.worlds=['maze:seed=9101','indoor:seed=9201']"
    - "dataset.splits.test=['maze:seed=9101','indoor:seed=9201']"
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=3
    - dataset.steps=256
  fresh_digits:          # a fresh held-out digit maze (Figure 6; BoW vocabulary from maze_digits' train split)
    - dataset=loop_closure
    - "dataset.loop_closure_worlds=['maze:seed=9102,digits=true']"
    - "dataset.splits.test=['maze:seed=9102,digits=true']"
    - dataset.loop_closure_episodes=3
    - dataset.loop_closure_steps=512
  maze_digits:
    - dataset=loop_closure
    - dataset.loop_closure_worlds=[maze1_digits,maze2_digits,maze3_digits,maze4_digits,maze5_digits,maze6_digits,maze7_digits,maze8_digits]
    - dataset.loop_closure_episodes=3
    - dataset.loop_closure_steps=512
  maze_long:
    - dataset=long
    - dataset.worlds=[]
    - dataset.loop_closure_worlds=[maze1_digits,maze2_digits,maze5_digits,maze6_digits,maze7_digits]
    - dataset.loop_closure_episodes=2
    - dataset.loop_closure_steps=1600
    - dataset.maps.window_stride=0
  doom:                  # Doom (ViZDoom / Freedoom2): 3 train levels, 1 val, the 8 test levels MAP25-32 (fixed splits)
    - dataset=vizdoom
    - "dataset.levels=[freedoom2.wad:MAP01,freedoom2.wad:MAP02,freedoom2.wad:MAP04,freedoom2.wad:MAP23,freedoom2.wad:MAP25,freedoom2.wad:MAP26,freedoom2.wad:MAP27,freedoom2.wad:MAP28,freedoom2.wad:MAP29,freedoom2.wad:MAP30,freedoom2.wad:MAP31,freedoom2.wad:MAP32]"
    - dataset.episodes_per_world=1
    - dataset.steps=256
  doom_long:             # Table I on Doom: one long route on test level MAP25, 15 % noise, revisits
    - dataset=vizdoom
    - "dataset.levels=[freedoom2.wad:MAP25]"
    - dataset.episodes_per_world=1
    - dataset.steps=1000
    - dataset.noise.sigma=0.15
    - dataset.maps.window_stride=0
    - "dataset.maps.global_steps=[448,980]"
    - dataset.maps.global_every=32
  doom_heldout:          # freedoom1 (held out: evaluated once, never used to choose anything)
    - dataset=vizdoom_heldout
    - "dataset.levels=[freedoom1.wad:E1M1,freedoom1.wad:E1M2,freedoom1.wad:E1M3]"
    - dataset.episodes_per_world=1
    - dataset.steps=256
stages:                  # extra esm-lit fit overrides per training stage (each of the 3 seeds runs them all)
  pretrain_bvu: [trainer.max_epochs=3, data.batch_size=64, model.mapper=small]
  pretrain_biclassi: [trainer.max_epochs=3, data.batch_size=64, model.mapper=biclassi]
  train_bvu: [trainer.max_epochs=2, data.batch_size=8, model.mapper=small, model.tbptt_k=8]
  pretrain_pu: [trainer.max_epochs=3, data.batch_size=32, model.place_net=small]
  pretrain_corrector: [trainer.max_epochs=1]
  finetune_esmn: [trainer.max_epochs=1, trainer.num_sanity_val_steps=0, ++trainer.limit_train_batches=0.34]
  train_lstm_direct: [trainer.max_epochs=2, trainer.num_sanity_val_steps=0]
  train_cnn3d_direct: [trainer.max_epochs=2, trainer.num_sanity_val_steps=0]
  pretrain_bvu_doom: [trainer.max_epochs=3, data.batch_size=64, model.mapper=small]      # Doom only
  pretrain_biclassi_doom: [trainer.max_epochs=3, data.batch_size=64, model.mapper=biclassi]
  pretrain_bvu_sim_doom: [trainer.max_epochs=3, data.batch_size=64, model.mapper=small]  # simulator + Doom
evals:                   # extra esm-lit evaluate overrides per evaluation stage
  table1: [max_episodes=3]                # 3 of the 4 test routes (maze6_digits x 2, maze7_digits)
  video: [max_steps=300]
  planner: [max_steps=448, n_goals=10, max_episodes=1]   # the first route up to Table I's first t
  doom_table1: ["t_values=[448,980]"]
sweeps:                  # 3 fits of 24 steps (batch 4) from the pretrained mapper; 4 validations on one route
  lambda_values: [0.25, 0.5, 0.75]
  lambda_overrides: [trainer.max_epochs=1, data.batch_size=4, ++trainer.limit_train_batches=24,
                     ++trainer.limit_val_batches=8]
  radius_values: [1.5, "${esm_lit.authors_radius_m:}"]
  recent_windows: [40, 160]
  mask_overrides: [++trainer.limit_val_batches=1]
