# esm-lit validate|test|predict experiment=NAME ckpt_path=PATH [key=value ...]
# ckpt_path: a checkpoint file, or "last"/"best" of the run folder ${paths.log_dir}/${experiment_name}/${run_name}.
defaults:
  - run_schema
  - _self_
  - data: maze
  - model: bvu_recurrent
  - trainer: default
  - callbacks: eval
  - logger: csv
  - paths: default
  - hydra: default
  - experiment: null
  - debug: null

task: test
experiment_name: default
run_name: ${now:%Y-%m-%d_%H-%M-%S}
seed: 0
ckpt_path: null
resume: false
optimized_metric: null
