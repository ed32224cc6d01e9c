# Composite ESMN (HDU + BVU + PU + GU) loaded from the pretrained stages.
defaults:
  - esmn_schema
  - _self_
mapper: paper
place_net: paper
lam: 0.5
image_size: ${data.image_size}
bvu_ckpt: null
pu_ckpt: null
corrector_ckpt: null
radius_m: 3.1622776601683795
recent_window: 80
alpha: 0.9
