# W&B sweep mirroring conf/hparams_search/bvu_lambda_optuna.yaml (needs a W&B server; offline use Hydra -m)
program: esm-lit
method: bayes
metric: {name: val/loss, goal: minimize}
parameters:
  model.lam: {distribution: uniform, min: 0.05, max: 0.95}
command: [esm-lit, fit, experiment=train_bvu, logger.wandb.offline=false, "${args_no_hyphens}"]
