# LSTM Direct (Table I baseline): the BVU's 2D-CNN encoder -> LSTM -> fully connected -> egocentric global map.
# mapper / map_size / mapper_kwargs are null: they follow bvu_ckpt (built-in: small, 32, {} without one).
defaults:
  - lstm_direct_schema
  - _self_
mapper: null
image_size: ${data.image_size}
bvu_ckpt: null
hidden: 256
out_size: 64
global_extent: 48.0
tbptt_k: 64
