# Weights & Biases, offline by default (WANDB_MODE=offline): runs live in <run folder>/wandb/ and are uploaded later
# with `wandb sync <run folder>/wandb/offline-run-*`. Every start is its own W&B run (W&B offline cannot resume a
# run): a resumed run is a new offline run with the same name in the same group, ids listed in
# <run folder>/wandb_ids.txt. name/group null: <experiment_name>/<run_name> (sweep jobs: .../<job number>, grouped
# by the sweep; `esm-lit reproduce` groups its stages by pipeline). See esm_lit/run/wandb_runs.py.
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  project: esm_lit
  name: null
  group: null
  save_dir: ${paths.output_dir}
  offline: true
  id: null
  resume: allow
  log_model: false
  tags: ${tags}
