# BVU recurrence m_t = U(S(m_{t-1}, A_t), m'_t) (Eq. 1-2) over windows, truncated BPTT.
defaults:
  - bvu_recurrent_schema
  - _self_
mapper: paper
merge: tanh
lam: 0.5
image_size: ${data.image_size}
lr: 2.0e-3
betas: [0.5, 0.999]
tbptt_k: 8
