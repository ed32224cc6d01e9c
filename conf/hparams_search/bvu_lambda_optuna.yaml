# @package _global_
# Optuna (TPE) over the BVU merge's lambda (Eq. 2; the default gated merge's prior mix of new evidence and warped
# state, merge.GatedMerge), maximising the paper-exact correlation of the window's final (t = 32) map with its GT,
# computed in the validation loop (val/map_cor, metrics.MapCorrelation). A merge without a lambda (clamp) refuses
# model.lam, so this search cannot run trials that ignore it.
# esm-lit fit -m experiment=train_bvu hparams_search=bvu_lambda_optuna run_name=lam_search
defaults:
  - override /hydra/sweeper: optuna
optimized_metric: val/map_cor
optimized_mode: max
hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: bvu_lambda
    n_jobs: 1
    direction: maximize
    n_trials: 12
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 4
    params:
      model.lam: interval(0.05, 0.95)
