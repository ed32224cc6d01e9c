# metrics.csv and hparams.yaml in <run folder>/csv/ (appended to on resume).
csv:
  _target_: esm_lit.run.csv_logger.ResumableCSVLogger
  save_dir: ${paths.output_dir}
  name: csv
  version: ""
