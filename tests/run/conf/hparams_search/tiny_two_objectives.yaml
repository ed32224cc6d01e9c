# @package _global_
# test-only: a two-objective Optuna search over the tiny model's lam (the shape of conf/hparams_search/esmn_optuna)
defaults:
  - override /hydra/sweeper: optuna
optimized_metric: val/loss
sweep_metrics: [val/loss, train/loss_epoch]
hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: tiny
    n_jobs: 1
    direction: [minimize, minimize]
    n_trials: 2
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 2
    params:
      model.lam: interval(0.1, 0.9)
