# BVU recurrence m_t = U(S(m_{t-1}, A_t), m'_t) (Eq. 1-2) over windows, truncated BPTT.
# merge: gated (confidence-weighted running average, merge.GatedMerge) by default: at the same quick budget it
# beat BiClassi on all three Fig. 5 metrics (MSE 0.026 / Cor 0.91 / MI 1.11 vs 0.033 / 0.87 / 1.00), while the
# paper's tanh with lam = 0.5 roughly halves every cell that left the view each step (tanh(0.5 m) < 0.5 m) and
# forgets (0.060 / 0.76 / 0.90); clamp (authors) 0.043 / 0.83 / 0.98. docs/results.md has the table + commands.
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
