# @package _global_
# esm-lit reproduce preset=paper [out_dir=PATH] [key=value ...]: the full-size run for a GPU (the paper's 64x64
# inputs, long trainings, t = 448 and 1,580). Schema: src/esm_lit/reproduce/config.py (ReproduceConfig).
defaults:
  - reproduce_schema
  - _self_

name: paper
image_size: 64
seed: 0
extra_seeds: [1, 2, 3, 4]  # 5 training seeds: Figures 5, 6, Table I and their training stages as <stage>@seed<k>
seed_evals:              # extra evaluate overrides of the extra seeds' runs
  fig6: ["methods=[PU]"]        # BoW, pixel-wise and chance do not depend on the training seed
  fig6_fresh: ["methods=[PU]"]
datasets:                # esm-lit generate overrides (out_dir, workers and dataset.seed are added)
  maze:                  # the training mix: mazes and the office floors (test mazes 6-8: Figures 4, 5)
    - dataset=paper
    - "dataset.worlds=[maze1,maze2,maze3,maze4,maze5,maze6,maze7,maze8,indoor1,indoor2,indoor3,indoor4,indoor6,'indoor:seed=9301']"
    - "dataset.splits.val=['indoor:seed=9301']"   # an indoor validation floor (choices are made on it, never on test)
    - dataset.loop_closure_worlds=[]
  indoor:                # the held-out floor (2D3DS area 5's stand-in)
    - dataset=paper
    - dataset.worlds=[indoor5]
    - dataset.loop_closure_worlds=[]
  fresh:                 # fresh held-out worlds from seeds used nowhere else (Figure 5); never tuned on
    - dataset=paper
    - "dataset.worlds=['maze:seed=9101','indoor:seed=9201']"
    - "dataset.splits.test=['maze:seed=9101','indoor:seed=9201']"
    - dataset.loop_closure_worlds=[]
    - dataset.episodes_per_world=4
  fresh_digits:          # a fresh held-out digit maze (Figure 6; BoW vocabulary from maze_digits' train split)
    - dataset=loop_closure
    - "dataset.loop_closure_worlds=['maze:seed=9102,digits=true']"
    - "dataset.splits.test=['maze:seed=9102,digits=true']"
    - dataset.loop_closure_episodes=4
  maze_digits:
    - dataset=loop_closure
    - dataset.loop_closure_worlds=[maze1_digits,maze2_digits,maze3_digits,maze4_digits,maze5_digits,maze6_digits,maze7_digits,maze8_digits]
    - dataset.loop_closure_episodes=4
  maze_long:
    - dataset=long
    - dataset.worlds=[]
    - dataset.loop_closure_worlds=[maze1_digits,maze2_digits,maze5_digits,maze6_digits]
    - dataset.loop_closure_episodes=3         # 3 test routes (maze6_digits) for Table I's spread
    - dataset.loop_closure_steps=2000
  doom:                  # Doom (ViZDoom / Freedoom2): all 32 levels, fixed splits (MAP01-20 / 21-24 / 25-32)
    - dataset=vizdoom
  doom_long:             # Table I on Doom: one long route per test level, 15 % noise, revisits
    - dataset=vizdoom
    - "dataset.levels=[freedoom2.wad:MAP25,freedoom2.wad:MAP26,freedoom2.wad:MAP27,freedoom2.wad:MAP28,freedoom2.wad:MAP29,freedoom2.wad:MAP30,freedoom2.wad:MAP31,freedoom2.wad:MAP32]"
    - dataset.episodes_per_world=1
    - dataset.steps=2000
    - dataset.noise.sigma=0.15
    - dataset.maps.window_stride=0
    - "dataset.maps.global_steps=[448,1580]"
    - dataset.maps.global_every=32
  doom_heldout:          # freedoom1 (held out: evaluated once, never used to choose anything)
    - dataset=vizdoom_heldout
stages:                  # extra esm-lit fit overrides per training stage
  pretrain_bvu: [trainer.max_epochs=30, model.mapper=paper]
  pretrain_biclassi: [trainer.max_epochs=30, model.mapper=biclassi]
  train_bvu: [trainer.max_epochs=20, model.mapper=paper]
  pretrain_pu: [trainer.max_epochs=15, model.place_net=paper]
  pretrain_corrector: [trainer.max_epochs=10]
  finetune_esmn: [trainer.max_epochs=1]  # mapper, merge, place net, corrector from the checkpoints
  train_lstm_direct: [trainer.max_epochs=30]
  train_cnn3d_direct: [trainer.max_epochs=30]
  pretrain_bvu_doom: [trainer.max_epochs=30, model.mapper=paper]
  pretrain_biclassi_doom: [trainer.max_epochs=30, model.mapper=biclassi]
  pretrain_bvu_sim_doom: [trainer.max_epochs=30, model.mapper=paper]
evals:                   # extra esm-lit evaluate overrides per evaluation stage
  video: [max_steps=600]
sweeps:
  lambda_values: [0.1, 0.3, 0.5, 0.7, 0.9]
  lambda_overrides: [trainer.max_epochs=2]
  radius_values: [1.0, 2.0, "${esm_lit.authors_radius_m:}", 4.5, 6.0]
  recent_windows: [20, 40, 80, 160]
  mask_overrides: []
