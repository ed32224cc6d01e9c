# @package _global_
# esm-lit evaluate fig4 root=PATH out_dir=PATH ckpt=CKPT [key=value ...]
# Keys: src/esm_lit/evaluation/configs.py (Fig4Config = the keyword arguments of evaluation/fig4.py's run).
defaults:
  - evaluate_fig4_schema
  - _self_
