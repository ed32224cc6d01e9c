# Place Unit: three-stream CNN with shared weights, triplet loss of Eq. 3. Keys and defaults:
# src/esm_lit/settings/place_unit.py (PlaceUnitSystemSettings; dim 128, distance mse).
defaults:
  - pu_schema
  - _self_
place_net: paper
image_size: ${data.image_size}
lr: 2.0e-4
