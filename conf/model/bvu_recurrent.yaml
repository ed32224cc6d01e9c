# BVU recurrence m_t = U(S(m_{t-1}, A_t), m'_t) (Eq. 1-2) over windows, truncated BPTT.
# merge: gated (confidence-weighted running average, merge.GatedMerge) by default, while the paper's tanh with
# lam = 0.5 roughly halves every cell that left the view each step (tanh(0.5 m) < 0.5 m) and forgets; clamp is the
# authors'. The comparison at the same budget: docs/notes/2026-12-merge-comparison.md.
# model.merge=tanh model.lam=0.5 is the paper's rule (pretrain with the same merge). lam: the lambda of Eq. 2 for
# tanh, the prior mix of new evidence and warped state for gated (merge.GatedMerge); unset = the merge's default
# (0.5); clamp has no lambda and refuses model.lam.
defaults:
  - bvu_recurrent_schema
  - _self_
# mapper, merge, map_size, map_extent, state_upsample: null = from model.init_from's checkpoint (the pretrained
# BVU), else the built-in paper mapper, gated merge, 32 x 32 cells (BVURecurrentSystem.ARCH_DEFAULTS)
image_size: ${data.image_size}
lr: 2.0e-3
betas: [0.5, 0.999]
tbptt_k: 8
