# @package _global_
# esm-lit evaluate fig6 root=PATH out_dir=PATH pu_ckpt=CKPT [key=value ...]
# Keys: src/esm_lit/evaluation/configs.py (Fig6Config = the keyword arguments of evaluation/fig6.py's run).
defaults:
  - evaluate_fig6_schema
  - _self_
