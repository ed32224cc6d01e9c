# Lightning Trainer; accelerator=auto picks a GPU when there is one.
_target_: lightning.pytorch.Trainer
default_root_dir: ${paths.output_dir}
accelerator: auto
strategy: auto
devices: 1
num_nodes: 1
max_epochs: 10
max_steps: -1  # Lightning's default: no step limit (trainer.max_steps=N stops after N optimizer steps)
min_epochs: 1
precision: 32-true
log_every_n_steps: 10
check_val_every_n_epoch: 1
num_sanity_val_steps: 2
deterministic: false
gradient_clip_val: null
