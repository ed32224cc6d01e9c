"""The paper's map mutual information: 256-level plug-in estimate in bits (authors_code.md §5.1)."""
from __future__ import annotations

from torch import Tensor

from esm_lit.metrics._aggregate import PairMapMetric
from esm_lit.metrics._cells import cell_weights, prepare_maps, reduce_maps
from esm_lit.metrics._entropy import mutual_information_bits
from esm_lit.metrics._normalize import quantize_levels

NUM_LEVELS = 256


def _map_mutual_information_update(
    preds: Tensor, target: Tensor, mask: Tensor | None = None, normalize: bool = True
) -> Tensor:
    """Checks, then per-map MI of ``int32(255 * P)`` and ``int32(255 * G)`` (half away from zero): (B,) bits."""
    p, g, mask = prepare_maps(preds, target, mask, normalize)
    return mutual_information_bits(quantize_levels(p, NUM_LEVELS), quantize_levels(g, NUM_LEVELS),
                                   cell_weights(p, mask), NUM_LEVELS)


def _map_mutual_information_compute(values: Tensor, reduction: str = "mean") -> Tensor:
    """Per-map MI (B,) -> mean over maps (0-dim) or the values (``reduction="none"``)."""
    return reduce_maps(values, reduction)


def map_mutual_information(
    preds: Tensor, target: Tensor, mask: Tensor | None = None, normalize: bool = True, reduction: str = "mean"
) -> Tensor:
    """Mutual information of map pairs exactly as the authors computed it (FEX 41714 ``ent`` on 256 levels).

    Both maps are mat2gray-scaled, quantised to levels ``round(255 * x)`` (MATLAB rounding, halves away from zero),
    and ``MI = sum p(a,b) log2(p(a,b) / (p(a) p(b)))`` is taken from the 256 x 256 joint histogram of the valid
    cells (plug-in, no bias correction). With 1024 cells this estimator is strongly biased upwards: independent
    random maps score about 0.7 bits (the paper's "Chance"). Use ``binned_map_mutual_information`` for an MI whose
    null is near 0.

    Args:
        preds, target: (B, H, W) real, any range. mask: optional (B, H, W) bool.
        normalize: False skips mat2gray (values must lie in [0, 1]).
        reduction: "mean" or "none".

    Returns:
        float64 bits in [0, log2(min(256, valid cells))]; 0-dim for "mean", (B,) for "none".

    >>> import torch
    >>> g = torch.tensor([[[0.0, 1.0], [0.0, 1.0]]])
    >>> float(map_mutual_information(g, g))  # H(G) = 1 bit
    1.0
    >>> float(map_mutual_information(torch.tensor([[[0.0, 0.0], [1.0, 1.0]]]), g))
    0.0
    """
    return _map_mutual_information_compute(_map_mutual_information_update(preds, target, mask, normalize), reduction)


class MapMutualInformation(PairMapMetric):
    """The paper's 256-level plug-in MI (bits) averaged over maps, with its ddof=1 std.

    ``update(preds, target, mask=None)``: (B, H, W) real each, mask (B, H, W) bool.
    ``compute()``: {"mi": mean, "mi_std": std, "mi_nan_count": 0, "count": maps}, 0-dim float64.

    >>> import torch
    >>> m = MapMutualInformation()
    >>> g = torch.tensor([[[0.0, 1.0], [0.0, 1.0]]])
    >>> m.update(g, g)
    >>> float(m.compute()["mi"])
    1.0
    """

    is_differentiable = False
    higher_is_better = True

    key = "mi"
    per_map = staticmethod(_map_mutual_information_update)
