# @package _global_
# esm-lit evaluate table1 root=PATH out_dir=PATH bvu_ckpt=CKPT pu_ckpt=CKPT corrector_ckpt=CKPT [key=value ...]
# Keys: src/esm_lit/evaluation/configs.py (Table1Config = the keyword arguments of evaluation/table1.py's run).
defaults:
  - evaluate_table1_schema
  - _self_
