# Place Unit: three-stream CNN with shared weights, triplet loss of Eq. 3.
defaults:
  - pu_schema
  - _self_
place_net: paper
image_size: ${data.image_size}
dim: 128
distance: mse
lr: 2.0e-4
