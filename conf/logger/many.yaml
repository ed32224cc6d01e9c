defaults:
  - wandb
  - csv
  - tensorboard
