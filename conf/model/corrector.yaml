# Map corrector (3D CNN over anchor map, recalled map and past global maps), regression loss. Keys and defaults
# (lr 1e-3): src/esm_lit/settings/correction.py (CorrectorSystemSettings).
defaults:
  - corrector_schema
  - _self_
