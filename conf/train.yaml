# esm-lit fit experiment=NAME [key=value ...]   (validate/test/predict use eval.yaml)
# The run folder is ${paths.log_dir}/${experiment_name}/${run_name}; give run_name to make a run resumable.
defaults:
  - run_schema
  - _self_
  - data: maze
  - model: bvu_recurrent
  - trainer: default
  - callbacks: default
  - logger: wandb
  - paths: default
  - hydra: default
  - experiment: null
  - hparams_search: null
  - debug: null

task: fit
experiment_name: default
run_name: ${now:%Y-%m-%d_%H-%M-%S}
seed: 0
ckpt_path: null
resume: true
test_after_fit: false
optimized_metric: val/loss
optimized_mode: min
