# @package _global_
# esm-lit evaluate planner root=PATH out_dir=PATH bvu_ckpt=CKPT pu_ckpt=CKPT [corrector_ckpt=CKPT] [key=value ...]
# Keys: src/esm_lit/evaluation/configs.py (PlannerConfig = the keyword arguments of evaluation/planner.py's run).
defaults:
  - evaluate_planner_schema
  - _self_
