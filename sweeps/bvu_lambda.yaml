# W&B sweep mirroring conf/hparams_search/bvu_lambda_optuna.yaml (needs a W&B server; offline use Hydra -m):
# lambda of the BVU merge (tanh or the default gated), objective the paper-exact correlation of the t = 32 map on
# validation (val/map_cor, maximised); each run selects its best checkpoint by the same metric.
program: esm-lit
method: bayes
metric: {name: val/map_cor, goal: maximize}
parameters:
  model.lam: {distribution: uniform, min: 0.05, max: 0.95}
command: [esm-lit, fit, experiment=train_bvu, logger.wandb.offline=false, "${args_no_hyphens}"]
