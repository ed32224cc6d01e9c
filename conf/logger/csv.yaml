# metrics.csv and hparams.yaml in <run folder>/csv/ (appended to on resume).
csv:
  _target_: lightning.pytorch.loggers.CSVLogger
  save_dir: ${paths.output_dir}
  name: csv
  version: ""
