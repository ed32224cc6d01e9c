# DDP simulated on the CPU: 2 processes (gloo), spawned in-process; for tests and for debugging DDP code paths.
defaults:
  - default
strategy: ddp_spawn
accelerator: cpu
devices: 2
