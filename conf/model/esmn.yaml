# Composite ESMN (HDU + BVU + PU + GU) loaded from the pretrained stages (model.bvu_ckpt, pu_ckpt, corrector_ckpt).
# Every key and its default: src/esm_lit/settings/ (esmn.py composes bvu, place_unit, memory, loop_closure,
# correction, optim); the schema esmn_schema is derived from it. The architecture keys (mapper, merge, map_size,
# map_extent, state_upsample, *_kwargs, place_net, pu_dim, distance, corrector) and lam are null: they follow the
# checkpoints they were trained with, or take the definition's defaults without one; setting one that disagrees
# with a checkpoint fails naming it. lam (the merge's lambda) may be overridden (it is swept).
defaults:
  - esmn_schema
  - _self_
image_size: ${data.image_size}   # frames fed to the model: must equal the checkpoints' image_size
