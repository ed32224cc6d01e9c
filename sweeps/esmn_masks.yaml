# W&B sweep mirroring conf/hparams_search/esmn_optuna.yaml (needs a W&B server; offline use Hydra -m).
# W&B sweeps optimise one metric: val/lc_ap (loop-closure AP, what radius_m, recent_window and sequence_length
# change); val/global_map_cor (what lam and write_window change) is logged by every run for the parallel-coordinates
# view. The Optuna search optimises both.
program: esm-lit
method: bayes
metric: {name: val/lc_ap, goal: maximize}
parameters:
  model.lam: {distribution: uniform, min: 0.05, max: 0.95}
  model.radius_m: {distribution: uniform, min: 1.0, max: 6.0}
  model.recent_window: {values: [20, 40, 60, 80, 100, 120, 140, 160, 180]}
  model.sequence_length: {values: [1, 10, 20]}
  model.write_window: {values: [16, 24, 32]}
command: [esm-lit, fit, experiment=finetune_esmn, logger.wandb.offline=false, "${args_no_hyphens}"]
