# @package _global_
# test-only: an experiment file with a misspelt data key (the schema must reject it)
defaults:
  - override /data: maze
data:
  windw: 16
