# Run folders: logs/<experiment_name>/<run_name> (one run) and logs/<experiment_name>/<run_name>/<job number> (-m).
defaults:
  - override job_logging: default
run:
  dir: ${paths.log_dir}/${experiment_name}/${run_name}
sweep:
  dir: ${paths.log_dir}/${experiment_name}/${run_name}
  subdir: ${hydra.job.num}
job:
  chdir: false
  env_set:
    WANDB_MODE: ${oc.env:WANDB_MODE,offline}
callbacks:
  sweep_table:
    _target_: esm_lit.run.sweep_table.SweepTableCallback
