# test-only model group entry (added with hydra.searchpath)
_target_: tiny_system.TinySystem
lam: 0.5
lr: 0.05
map_size: 8
