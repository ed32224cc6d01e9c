# BVU mapper g(I_t) -> m'_t trained per frame against the current-step GT local map (L2).
defaults:
  - bvu_per_frame_schema
  - _self_
mapper: paper
image_size: ${data.image_size}
lr: 2.0e-3
betas: [0.5, 0.999]
