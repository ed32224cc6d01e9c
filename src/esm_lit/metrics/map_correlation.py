"""The paper's map correlation: MATLAB ``corr2``, Pearson's r over all cells of one map (authors_code.md §5.1)."""
from __future__ import annotations

import torch
from torch import Tensor

from esm_lit.metrics._aggregate import PairMapMetric
from esm_lit.metrics._cells import cell_mean, cell_weights, prepare_maps, reduce_maps


def _is_constant(x: Tensor, mask: Tensor | None) -> Tensor:
    """(B, H, W) -> (B,) bool: the map takes one value on its valid cells."""
    lo = x if mask is None else torch.where(mask, x, torch.inf)
    hi = x if mask is None else torch.where(mask, x, -torch.inf)
    return lo.amin((-2, -1)) == hi.amax((-2, -1))


def _map_correlation_update(
    preds: Tensor, target: Tensor, mask: Tensor | None = None, normalize: bool = True
) -> Tensor:
    """Checks, then per-map Pearson r over the valid cells: (B,) float64 in [-1, 1], NaN where a map is constant."""
    p, g, mask = prepare_maps(preds, target, mask, normalize)
    w = cell_weights(p, mask)
    dp = p - cell_mean(p, mask)[:, None, None]
    dg = g - cell_mean(g, mask)[:, None, None]
    num = (w * dp * dg).sum((-2, -1))
    den = torch.sqrt((w * dp * dp).sum((-2, -1)) * (w * dg * dg).sum((-2, -1)))
    r = (num / den).clamp(-1.0, 1.0)
    constant = _is_constant(p, mask) | _is_constant(g, mask)
    return torch.where(constant, torch.full_like(r, float("nan")), r)


def _map_correlation_compute(values: Tensor, reduction: str = "mean") -> Tensor:
    """Per-map r (B,) -> NaN-skipping mean over maps (0-dim) or the values (``reduction="none"``)."""
    return reduce_maps(values, reduction)


def map_correlation(
    preds: Tensor, target: Tensor, mask: Tensor | None = None, normalize: bool = True, reduction: str = "mean"
) -> Tensor:
    """Pearson correlation of map pairs (MATLAB ``corr2`` of the mat2gray-scaled maps).

    ``r = sum((P - mean P)(G - mean G)) / sqrt(sum((P - mean P)**2) * sum((G - mean G)**2))`` over the valid cells.
    A constant map (either side) gives NaN, as corr2 does (0/0); "mean" skips NaN (MATLAB ``nanmean``) and the class
    reports how many there were.

    Args:
        preds, target: (B, H, W) real, any range. mask: optional (B, H, W) bool.
        normalize: False skips mat2gray (values must lie in [0, 1]; r is scale-invariant anyway, except that
            mat2gray clips constant maps).
        reduction: "mean" or "none".

    Returns:
        float64 in [-1, 1] (or NaN); 0-dim for "mean", (B,) for "none".

    >>> import torch
    >>> g = torch.tensor([[[0.0, 1.0], [0.0, 1.0]], [[0.0, 1.0], [0.0, 1.0]]])
    >>> p = torch.tensor([[[0.0, 0.9], [0.1, 1.0]], [[0.2, 0.2], [0.2, 0.2]]])
    >>> map_correlation(p, g, reduction="none")
    tensor([0.9939,    nan], dtype=torch.float64)
    """
    return _map_correlation_compute(_map_correlation_update(preds, target, mask, normalize), reduction)


class MapCorrelation(PairMapMetric):
    """Map correlation (corr2) averaged over maps, NaN-skipping, with its ddof=1 std and the NaN count.

    ``update(preds, target, mask=None)``: (B, H, W) real each, mask (B, H, W) bool.
    ``compute()``: {"cor": nanmean, "cor_std": nanstd, "cor_nan_count": maps with a constant side, "count": maps}.

    >>> import torch
    >>> m = MapCorrelation()
    >>> p = torch.tensor([[[0.0, 0.9], [0.1, 1.0]], [[0.2, 0.2], [0.2, 0.2]]])  # the second map is constant
    >>> m.update(p, torch.tensor([[[0.0, 1.0], [0.0, 1.0]]] * 2))
    >>> out = m.compute()
    >>> round(float(out["cor"]), 4), int(out["cor_nan_count"]), int(out["count"])
    (0.9939, 1, 2)
    """

    is_differentiable = True
    higher_is_better = True

    key = "cor"
    per_map = staticmethod(_map_correlation_update)
