# W&B sweep mirroring conf/hparams_search/esmn_optuna.yaml (needs a W&B server; offline use Hydra -m)
program: esm-lit
method: bayes
metric: {name: val/loss, goal: minimize}
parameters:
  model.lam: {distribution: uniform, min: 0.05, max: 0.95}
  model.radius_m: {distribution: uniform, min: 1.0, max: 6.0}
  model.recent_window: {values: [20, 40, 60, 80, 100, 120, 140, 160, 180]}
  model.sequence_length: {values: [1, 10, 20]}
  # model.write_window: {values: [16, 24, 32, 48]}   # when ESMNSystem takes a GU write window
command: [esm-lit, fit, experiment=finetune_esmn, logger.wandb.offline=false, "${args_no_hyphens}"]
