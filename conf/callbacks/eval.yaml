defaults:
  - progress_bar
  - _self_
