# BVU mapper g(I_t) -> m'_t trained per frame against the current-step GT local map (L2).
# merge must match the recurrent stage's (model.merge=gated gives the mapper its confidence channel; the
# per-frame map is then sigmoid(m'_t)); model.merge=tanh pretrains for the paper's merge. model.lam (unset: the
# merge's default) shapes the per-frame map only for tanh (tanh(lam softplus(m'))); clamp refuses it. mapper=biclassi
# integrates with its own union merge (merge and lam unused). Validation logs val/map_* (Figure-5 metrics of the
# window's final-step map; per-frame maps for 1-step windows) beside val/loss, the stage's optimized metric.
defaults:
  - bvu_per_frame_schema
  - _self_
mapper: paper
merge: gated
image_size: ${data.image_size}
lr: 2.0e-3
betas: [0.5, 0.999]
