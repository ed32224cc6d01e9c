# @package _global_
# esm-lit evaluate fig5 root=PATH out_dir=PATH models.BVU=CKPT models.BiClassi=CKPT models.Chance=chance [...]
# Keys: src/esm_lit/evaluation/configs.py (Fig5Config = the keyword arguments of evaluation/fig5.py's run).
defaults:
  - evaluate_fig5_schema
  - _self_
