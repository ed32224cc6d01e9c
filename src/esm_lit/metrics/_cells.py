"""Per-map cell statistics with an optional validity mask, and the shared check-then-normalise step."""
from __future__ import annotations

import torch
from torch import Tensor

from esm_lit.metrics._checks import check_maps
from esm_lit.metrics._normalize import mat2gray


def prepare_maps(
    preds: Tensor, target: Tensor, mask: Tensor | None = None, normalize: bool = True
) -> tuple[Tensor, Tensor, Tensor | None]:
    """Check (B, H, W) map pairs and, if ``normalize``, apply per-map ``mat2gray`` (within the mask). float64 out."""
    preds, target, mask = check_maps(preds, target, mask, normalize=normalize)
    if normalize:
        preds, target = mat2gray(preds, mask, "preds"), mat2gray(target, mask, "target")
    return preds, target, mask


def cell_weights(x: Tensor, mask: Tensor | None) -> Tensor:
    """(B, H, W) float64 weights: 1 on valid cells, 0 elsewhere."""
    return torch.ones_like(x, dtype=torch.float64) if mask is None else mask.to(torch.float64)


def cell_mean(x: Tensor, mask: Tensor | None = None) -> Tensor:
    """Mean of (B, H, W) values over each map's valid cells -> (B,)."""
    w = cell_weights(x, mask)
    return (x * w).sum((-2, -1)) / w.sum((-2, -1))


def reduce_maps(values: Tensor, reduction: str) -> Tensor:
    """Per-map values (B,) -> their NaN-skipping mean (``"mean"``, 0-dim) or themselves (``"none"``)."""
    if reduction == "none":
        return values
    if reduction == "mean":
        return torch.nanmean(values)
    raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")
