# @package _global_
# Optuna (TPE) over lambda, the loop-closure masks (closeness radius, recent-visit window) and sequence length
# [+ GU write window].
# esm-lit fit experiment=finetune_esmn -m hparams_search=esmn_optuna run_name=esmn_search
defaults:
  - override /hydra/sweeper: optuna
optimized_metric: val/loss
optimized_mode: min
hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: esmn_masks
    n_jobs: 1
    direction: minimize
    n_trials: 30
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 10
    params:
      model.lam: interval(0.05, 0.95)
      model.radius_m: interval(1.0, 6.0)
      model.recent_window: range(20, 200, step=20)
      model.sequence_length: choice(1, 10, 20)   # loop-closure sequence matching (1: single view)
      # GU write window: ESMNSystem has no write-window argument yet; enable when it lands:
      # model.write_window: choice(16, 24, 32, 48)
