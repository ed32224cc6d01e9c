# @package _global_
# Optuna (multi-objective TPE) over the ESMN's lambda, loop-closure masks (closeness radius, recent-visit window),
# loop-closure sequence length and GU write window, against what they change, both measured in finetune_esmn's
# validation on the val route: loop-closure AP (val/lc_ap: radius_m, recent_window, sequence_length) and the
# paper-exact correlation of the final global map (val/global_map_cor: lam, write_window, and the closures'
# corrections). The job returns [val/lc_ap, val/global_map_cor] (sweep_metrics); the best checkpoint of each job
# is picked by optimized_metric.
# esm-lit fit experiment=finetune_esmn -m hparams_search=esmn_optuna run_name=esmn_search model.bvu_ckpt=... ...
defaults:
  - override /hydra/sweeper: optuna
optimized_metric: val/global_map_cor
optimized_mode: max
sweep_metrics: [val/lc_ap, val/global_map_cor]
hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: esmn_masks
    n_jobs: 1
    direction: [maximize, maximize]
    n_trials: 30
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 10
    params:
      model.lam: interval(0.05, 0.95)            # the merge's lambda (reaches merges that take one)
      model.radius_m: interval(1.0, 6.0)         # closeness mask, metres (authors: sqrt(10))
      model.recent_window: range(20, 200, step=20)  # recent-visit mask, steps (authors: 80)
      model.sequence_length: choice(1, 10, 20)   # loop-closure sequence matching (1: single view)
      model.write_window: choice(16, 24, 32)     # GU write window, cells of the 32-cell local map (32: paper)
