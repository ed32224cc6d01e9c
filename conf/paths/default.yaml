defaults:
  - paths_schema
  - _self_
root_dir: ${oc.env:ESM_LIT_ROOT,${esm_lit.cwd:}}
data_dir: ${paths.root_dir}/data
log_dir: ${paths.root_dir}/logs
output_dir: ${hydra:runtime.output_dir}
