"""MATLAB-compatible normalisation and rounding used by the paper's metrics (authors_code.md §5.1)."""
from __future__ import annotations

import torch
from torch import Tensor


def mat2gray(x: Tensor, mask: Tensor | None = None, name: str = "x") -> Tensor:
    """Per-map min-max scaling to [0, 1] with MATLAB ``mat2gray`` semantics.

    x: (..., H, W) real; the min and max are taken over the last two dims (over the ``mask``-valid cells only when a
    (..., H, W) bool mask is given). A non-constant map becomes ``(x - min) / (max - min)``. A constant map (max ==
    min) is returned as ``clamp(x, 0, 1)``, which is what MATLAB's mat2gray does: it skips the scaling and clips
    to [0, 1]. So a constant 0 map stays 0, a constant 0.3 map stays 0.3, a constant 7 map becomes 1.
    Returns float64 of the same shape; cells outside the mask are set to 0.
    ValueError (naming ``name`` and the first such map) when a map's range ``max - min`` overflows float64 (e.g.
    values 1e308 and -1e308), where the scaling would silently give NaN.
    """
    x = x.to(torch.float64)
    if mask is None:
        lo = x.amin(dim=(-2, -1), keepdim=True)
        hi = x.amax(dim=(-2, -1), keepdim=True)
    else:
        lo = torch.where(mask, x, torch.inf).amin(dim=(-2, -1), keepdim=True)
        hi = torch.where(mask, x, -torch.inf).amax(dim=(-2, -1), keepdim=True)
    delta = hi - lo
    overflow = torch.isinf(delta) & torch.isfinite(lo) & torch.isfinite(hi)
    if bool(overflow.any()):
        idx = torch.nonzero(overflow.flatten()).flatten()
        first = int(idx[0])
        raise ValueError(f"{name}: the value range of {idx.numel()} map(s) overflows float64 (e.g. flat map index "
                         f"{first}: max {float(hi.flatten()[first]):.6g} - min {float(lo.flatten()[first]):.6g} = "
                         f"inf); rescale the maps before scoring them")
    constant = delta == 0
    scaled = (x - lo) / torch.where(constant, torch.ones_like(delta), delta)
    out = torch.where(constant, x, scaled).clamp(0.0, 1.0)
    return out if mask is None else torch.where(mask, out, torch.zeros_like(out))


def round_half_away(x: Tensor) -> Tensor:
    """Round to the nearest integer, halves away from zero (MATLAB ``round`` / ``int32``), unlike ``torch.round``.

    Exact for every float: 2.5 -> 3, -2.5 -> -3, 0.49999999999999994 -> 0. Returns the input dtype.
    """
    t = torch.trunc(x)
    return t + torch.where((x - t).abs() >= 0.5, torch.sign(x), torch.zeros_like(x))


def quantize_levels(x: Tensor, num_levels: int = 256) -> Tensor:
    """The authors' MI quantisation ``int32((num_levels - 1) * x)`` of x in [0, 1]: int64 levels 0..num_levels-1."""
    return round_half_away((num_levels - 1) * x).to(torch.int64)


def equal_width_bins(x: Tensor, num_bins: int) -> Tensor:
    """Fixed equal-width bins of [0, 1]: bin ``min(floor(num_bins * x), num_bins - 1)``, int64.

    With ``num_bins=2`` this is the binarisation ``x >= 0.5``.
    """
    return torch.floor(num_bins * x).clamp(0, num_bins - 1).to(torch.int64)
