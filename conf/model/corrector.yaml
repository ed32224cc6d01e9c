# Map corrector (3D CNN over anchor map, recalled map and past global maps), regression loss.
defaults:
  - corrector_schema
  - _self_
lr: 1.0e-3
