# Composite ESMN (HDU + BVU + PU + GU) loaded from the pretrained stages.
defaults:
  - esmn_schema
  - _self_
bvu_ckpt: null
pu_ckpt: null
corrector_ckpt: null
lam: 0.5
closeness_radius_m: 3.162
recent_window: 80
write_window: 32
alpha: 0.5
