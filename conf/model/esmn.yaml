# Composite ESMN (HDU + BVU + PU + GU) loaded from the pretrained stages.
# Architecture keys (mapper, merge, map_size, map_extent, state_upsample, *_kwargs, place_net, pu_dim, distance,
# corrector) are null: they follow the checkpoints (bvu_ckpt, pu_ckpt, corrector_ckpt) they were trained with, or
# take ESMNSystem's built-in defaults without one; setting one that disagrees with a checkpoint fails naming it.
# lam (the merge's lambda) is the BVU checkpoint's when null and may be overridden (it is swept).
defaults:
  - esmn_schema
  - _self_
mapper: null
merge: null
lam: null
place_net: null
image_size: ${data.image_size}   # frames fed to the model: must equal the checkpoints' image_size
bvu_ckpt: null
pu_ckpt: null
corrector_ckpt: null
radius_m: 3.1622776601683795     # loop-closure closeness mask (m, on the measured positions)
recent_window: 80                # loop-closure recent-visit mask (steps)
alpha: 0.9
sequence_length: 1               # views per loop-closure query (1: the paper's single view)
write_window: null               # GU write window (cells of the local map written per step; null = all, paper)
