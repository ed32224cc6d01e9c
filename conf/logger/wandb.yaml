# Weights & Biases, offline by default (WANDB_MODE=offline): the run lives in <run folder>/wandb/ and can be
# uploaded later with `wandb sync <run folder>/wandb/offline-run-*`. The W&B run id is kept in
# <run folder>/wandb_id.txt, so a resumed run (ckpt_path=last) continues the same W&B run.
wandb:
  _target_: lightning.pytorch.loggers.WandbLogger
  project: esm_lit
  name: ${experiment_name}/${run_name}
  group: ${experiment_name}
  save_dir: ${paths.output_dir}
  offline: true
  id: null
  resume: allow
  log_model: false
  tags: ${tags}
