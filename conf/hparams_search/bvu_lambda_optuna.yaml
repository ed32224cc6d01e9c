# @package _global_
# Optuna (TPE) over the BVU merge weight lambda of Eq. 2, minimising ${optimized_metric}.
# esm-lit fit experiment=train_bvu -m hparams_search=bvu_lambda_optuna run_name=lam_search
defaults:
  - override /hydra/sweeper: optuna
optimized_metric: val/loss
optimized_mode: min
hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: bvu_lambda
    n_jobs: 1
    direction: minimize
    n_trials: 12
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 4
    params:
      model.lam: interval(0.05, 0.95)
