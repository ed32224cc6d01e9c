"""Plug-in (histogram) entropies and mutual information of integer-level maps, batched and mask-weighted."""
from __future__ import annotations

import math

import torch
from torch import Tensor


def _entropy_bits(keys: Tensor, weights: Tensor, num_keys: int) -> tuple[Tensor, Tensor]:
    """keys: (B, N) int64 in [0, num_keys); weights: (B, N) float64 counts.

    Returns (H, m): the plug-in entropy in bits of each row's weighted histogram, (B,) float64, and the number of
    non-empty bins, (B,) float64. Only occupied bins are materialised, so num_keys may be large (256**2).
    """
    B = keys.shape[0]
    offset = torch.arange(B, device=keys.device)[:, None] * num_keys
    uniq, inverse = torch.unique((keys + offset).reshape(-1), return_inverse=True)
    counts = torch.zeros(uniq.numel(), dtype=torch.float64, device=keys.device).index_add_(
        0, inverse, weights.reshape(-1))
    row = torch.div(uniq, num_keys, rounding_mode="floor")
    n = weights.sum(1)
    p = counts / n[row]
    occupied = counts > 0
    plogp = torch.where(occupied, -p * torch.log2(torch.where(occupied, p, torch.ones_like(p))), torch.zeros_like(p))
    H = torch.zeros(B, dtype=torch.float64, device=keys.device).index_add_(0, row, plogp)
    m = torch.zeros(B, dtype=torch.float64, device=keys.device).index_add_(0, row, occupied.to(torch.float64))
    return H, m


def mutual_information_bits(
    a: Tensor, b: Tensor, weights: Tensor, num_levels: int, miller_madow: bool = False
) -> Tensor:
    """Plug-in MI ``sum p(a,b) log2(p(a,b) / (p(a) p(b)))`` = H(A) + H(B) - H(A,B) of level maps, in bits.

    a, b: (B, ...) int64 levels in [0, num_levels); weights: (B, ...) float64 (1 = valid cell, 0 = ignored).
    ``miller_madow=True`` applies the Miller-Madow correction ``(m - 1) / (2 n ln 2)`` to each of the three entropies
    (m = non-empty bins, n = valid cells), i.e. adds ``(m_A + m_B - m_AB - 1) / (2 n ln 2)`` to the MI.
    Returns (B,) float64.
    """
    a, b, w = a.flatten(1), b.flatten(1), weights.flatten(1).to(torch.float64)
    h_a, m_a = _entropy_bits(a, w, num_levels)
    h_b, m_b = _entropy_bits(b, w, num_levels)
    h_ab, m_ab = _entropy_bits(a * num_levels + b, w, num_levels * num_levels)
    mi = h_a + h_b - h_ab
    if miller_madow:
        mi = mi + (m_a + m_b - m_ab - 1.0) / (2.0 * w.sum(1) * math.log(2.0))
    return mi
