"""A map MI with a small estimator bias: few fixed bins (default: binarised at 0.5) plus Miller-Madow correction.

Why not the paper's estimator: 256 levels on 1024 cells leave ~4 samples per prediction level, and the plug-in MI of
independent maps is then ~0.7 bits (the authors' Chance, above several of their models). The plug-in bias is about
``(k_P - 1)(k_G - 1) / (2 n ln 2)`` bits; Miller-Madow removes this first-order term, which suffices only when the
bins are well filled. With 2 x 2 bins and n = 1024 the bias before correction is ~0.0007 bits, after correction its
mean is ~0 (tests/metrics/test_mutual_information_null.py measures both, and that 256-bin Miller-Madow stays biased).
The maps' free-space semantics (1 = free) make the 0.5 binarisation the natural choice; more bins are an option.
"""
from __future__ import annotations

import functools

from torch import Tensor

from esm_lit.metrics._aggregate import PerMapMetric
from esm_lit.metrics._cells import cell_weights, prepare_maps, reduce_maps
from esm_lit.metrics._entropy import mutual_information_bits
from esm_lit.metrics._normalize import equal_width_bins
from esm_lit.metrics.random_null import NULL_MODES, random_map_null

BIAS_CORRECTIONS = ("miller_madow", "none")


def _check_options(num_bins: int, bias_correction: str) -> None:
    if not isinstance(num_bins, int) or num_bins < 2:
        raise ValueError(f"num_bins must be an int >= 2, got {num_bins!r}")
    if bias_correction not in BIAS_CORRECTIONS:
        raise ValueError(f"bias_correction must be one of {BIAS_CORRECTIONS}, got {bias_correction!r}")


def _binned_mutual_information_update(
    preds: Tensor,
    target: Tensor,
    mask: Tensor | None = None,
    normalize: bool = True,
    num_bins: int = 2,
    bias_correction: str = "miller_madow",
) -> Tensor:
    """Checks, then per-map MI (bits) of the maps in ``num_bins`` equal-width bins of [0, 1]: (B,) float64."""
    _check_options(num_bins, bias_correction)
    p, g, mask = prepare_maps(preds, target, mask, normalize)
    return mutual_information_bits(equal_width_bins(p, num_bins), equal_width_bins(g, num_bins),
                                   cell_weights(p, mask), num_bins, miller_madow=bias_correction == "miller_madow")


def _binned_mutual_information_compute(values: Tensor, reduction: str = "mean") -> Tensor:
    """Per-map MI (B,) -> mean over maps (0-dim) or the values (``reduction="none"``)."""
    return reduce_maps(values, reduction)


def binned_map_mutual_information(
    preds: Tensor,
    target: Tensor,
    mask: Tensor | None = None,
    normalize: bool = True,
    num_bins: int = 2,
    bias_correction: str = "miller_madow",
    reduction: str = "mean",
) -> Tensor:
    """MI in bits between map pairs after binning into ``num_bins`` fixed bins of [0, 1] (bin = floor(num_bins x)).

    Args:
        preds, target: (B, H, W) real, any range (mat2gray per map unless ``normalize=False``).
        mask: optional (B, H, W) bool.
        num_bins: >= 2; 2 = free/not-free at 0.5.
        bias_correction: "miller_madow" (default) or "none" (plug-in).
        reduction: "mean" or "none".

    Returns:
        float64 bits; the plug-in value lies in [0, log2(num_bins)], Miller-Madow shifts it by
        ``(m_P + m_G - m_PG - 1) / (2 n ln 2)`` (O(1/n), either sign); 0-dim or (B,).
        Report it with its null: ``binned_map_mutual_information_null`` or the class's ``mi_binned_null``.

    >>> import torch
    >>> g = torch.tensor([[[0.0, 1.0], [0.0, 1.0]]])
    >>> float(binned_map_mutual_information(g, g, bias_correction="none"))
    1.0
    """
    values = _binned_mutual_information_update(preds, target, mask, normalize, num_bins, bias_correction)
    return _binned_mutual_information_compute(values, reduction)


def binned_map_mutual_information_null(
    preds: Tensor,
    target: Tensor,
    mask: Tensor | None = None,
    normalize: bool = True,
    num_bins: int = 2,
    bias_correction: str = "miller_madow",
    mode: str = "shuffle",
    num_draws: int = 4,
    seed: int = 0,
) -> Tensor:
    """The binned MI's random-map null per map: mean over ``num_draws`` random maps (see ``random_map_null``), (B,)."""
    metric = functools.partial(_binned_mutual_information_update, normalize=normalize, num_bins=num_bins,
                               bias_correction=bias_correction)
    return random_map_null(metric, target, preds, mask, mode, num_draws, seed).mean(0)


class BinnedMapMutualInformation(PerMapMetric):
    """Binned, bias-corrected map MI averaged over maps, always reported with its random-map null.

    ``update(preds, target, mask=None)``: (B, H, W) real each, mask (B, H, W) bool.
    ``compute()``: {"mi_binned", "mi_binned_std", "mi_binned_null", "mi_binned_null_std", "*_nan_count", "count"},
    0-dim float64 bits. The null is the same estimator on cell-shuffled predictions (``null="shuffle"``, default,
    deterministic under DDP) or on U(0, 1) maps (``null="uniform"``), averaged over ``num_null_draws`` per map.

    >>> import torch
    >>> m = BinnedMapMutualInformation(bias_correction="none")
    >>> g = torch.tensor([[[0.0, 1.0], [0.0, 1.0]]])
    >>> m.update(g, g)
    >>> float(m.compute()["mi_binned"])
    1.0
    """

    is_differentiable = False
    higher_is_better = True

    def __init__(
        self,
        num_bins: int = 2,
        bias_correction: str = "miller_madow",
        normalize: bool = True,
        null: str = "shuffle",
        num_null_draws: int = 4,
        seed: int = 0,
        **kwargs,
    ) -> None:
        _check_options(num_bins, bias_correction)
        if null not in NULL_MODES:
            raise ValueError(f"null must be one of {NULL_MODES}, got {null!r}")
        super().__init__(keys=("mi_binned", "mi_binned_null"), **kwargs)
        self.num_bins, self.bias_correction, self.normalize = num_bins, bias_correction, normalize
        self.null, self.num_null_draws, self.seed = null, num_null_draws, seed

    def update(self, preds: Tensor, target: Tensor, mask: Tensor | None = None) -> None:
        """preds, target: (B, H, W); mask: optional (B, H, W) bool."""
        opts = dict(normalize=self.normalize, num_bins=self.num_bins, bias_correction=self.bias_correction)
        value = _binned_mutual_information_update(preds, target, mask, **opts)
        null = binned_map_mutual_information_null(preds, target, mask, **opts, mode=self.null,
                                                  num_draws=self.num_null_draws, seed=self.seed)
        self._accumulate({"mi_binned": value, "mi_binned_null": null})
