"""The paper's "normalized MSE" between a predicted and a ground-truth map (Eq. 6; authors_code.md §5.1)."""
from __future__ import annotations

from torch import Tensor

from esm_lit.metrics._aggregate import PairMapMetric
from esm_lit.metrics._cells import cell_mean, prepare_maps, reduce_maps


def _map_mse_update(preds: Tensor, target: Tensor, mask: Tensor | None = None, normalize: bool = True) -> Tensor:
    """Checks, then per-map ``mean((mat2gray(P) - mat2gray(G))**2)`` over the valid cells: (B,) float64 in [0, 1]."""
    p, g, mask = prepare_maps(preds, target, mask, normalize)
    return cell_mean((p - g) ** 2, mask)


def _map_mse_compute(values: Tensor, reduction: str = "mean") -> Tensor:
    """Per-map MSE (B,) -> mean over maps (0-dim) or the values (``reduction="none"``)."""
    return reduce_maps(values, reduction)


def map_mse(
    preds: Tensor, target: Tensor, mask: Tensor | None = None, normalize: bool = True, reduction: str = "mean"
) -> Tensor:
    """Normalised MSE of map pairs, as the authors computed it: ``sum((G - P)**2) / (H*W)`` after ``mat2gray``.

    Args:
        preds: (B, H, W) real, any range (each map is min-max scaled with MATLAB mat2gray semantics).
        target: (B, H, W) real, any range, scaled the same way.
        mask: optional (B, H, W) bool; only valid cells enter the min-max scaling and the mean.
        normalize: False skips mat2gray; values must then lie in [0, 1].
        reduction: "mean" (over maps) or "none" (per map, (B,)).

    Returns:
        float64, in [0, 1]; 0-dim for "mean", (B,) for "none".

    >>> import torch
    >>> g = torch.tensor([[[0.0, 1.0], [0.0, 1.0]]])
    >>> float(map_mse(2 * g + 5, g))  # same map up to an affine change of grey levels
    0.0
    >>> float(map_mse(torch.tensor([[[0.0, 0.5], [0.0, 1.0]]]), g))
    0.0625
    """
    return _map_mse_compute(_map_mse_update(preds, target, mask, normalize), reduction)


class MapMSE(PairMapMetric):
    """Normalised map MSE averaged over maps, with its ddof=1 standard deviation.

    ``update(preds, target, mask=None)``: (B, H, W) real each, mask (B, H, W) bool.
    ``compute()``: {"mse": mean, "mse_std": std, "mse_nan_count": 0, "count": number of maps}, 0-dim float64.

    >>> import torch
    >>> m = MapMSE()
    >>> m.update(torch.tensor([[[0.0, 0.5], [0.0, 1.0]]]), torch.tensor([[[0.0, 1.0], [0.0, 1.0]]]))
    >>> float(m.compute()["mse"])
    0.0625
    """

    is_differentiable = True
    higher_is_better = False

    key = "mse"
    per_map = staticmethod(_map_mse_update)
