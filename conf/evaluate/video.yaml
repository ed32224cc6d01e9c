# @package _global_
# esm-lit evaluate video root=PATH out_dir=PATH esmn_ckpt=CKPT [split=test] [episode=0] [max_steps=N] [fps=10]
# Keys: src/esm_lit/evaluation/configs.py (VideoConfig = the keyword arguments of evaluation/video.py's run).
defaults:
  - evaluate_video_schema
  - _self_
