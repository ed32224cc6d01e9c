"""OccAnt-style map quality (Ramakrishnan et al., ECCV 2020): free/occupied precision, recall, F1, IoU, map accuracy.

Each map is thresholded (cell is free when its scaled value >= ``threshold``); per map, with TP/FP/FN counted over
the valid cells: precision = TP / (TP + FP), recall = TP / (TP + FN), F1 = 2PR / (P + R), IoU = TP / (TP + FP + FN),
each 0 when its denominator is 0 (as OccAnt's ``x / (d + 1e-8)``). Map accuracy = (TP_free + TP_occupied) cells x
cell_size**2, in m**2 (OccAnt's ``map_accuracy``). Per-map values are averaged over maps, as OccAnt's
``reduction="mean"``. OccAnt thresholds probabilities with ``> 0.5``; here ``>=`` (the same binarisation as the
2-bin MI). The occupied channel is optional: the paper's maps are free-space only (1 = free, 0 = unknown or occupied).
"""
from __future__ import annotations

import torch
from torch import Tensor

from esm_lit.metrics._aggregate import PerMapMetric
from esm_lit.metrics._cells import prepare_maps, reduce_maps

RATES = ("precision", "recall", "f1", "iou")


def _ratio(num: Tensor, den: Tensor) -> Tensor:
    return torch.where(den > 0, num / torch.where(den > 0, den, torch.ones_like(den)), torch.zeros_like(num))


def _rates(pred: Tensor, gt: Tensor, valid: Tensor) -> dict[str, Tensor]:
    """Boolean (B, H, W) maps -> per-map precision, recall, F1, IoU and TP count, each (B,) float64."""
    pred, gt = pred & valid, gt & valid
    tp = (pred & gt).sum((-2, -1)).to(torch.float64)
    fp = (pred & ~gt).sum((-2, -1)).to(torch.float64)
    fn = (~pred & gt).sum((-2, -1)).to(torch.float64)
    precision, recall = _ratio(tp, tp + fp), _ratio(tp, tp + fn)
    return {"precision": precision, "recall": recall, "f1": _ratio(2 * precision * recall, precision + recall),
            "iou": _ratio(tp, tp + fp + fn), "tp": tp}


def _check_options(threshold: float, cell_size: float) -> None:
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold must lie in [0, 1], got {threshold}")
    if not cell_size > 0:
        raise ValueError(f"cell_size must be > 0 metres, got {cell_size}")


def check_occupied_args(preds_occupied: Tensor | None, target_occupied: Tensor | None,
                        expected: bool | None = None) -> None:
    """ValueError unless the occupied pair is given together (and, if ``expected`` is set, exactly when expected)."""
    given = preds_occupied is not None
    if given != (target_occupied is not None):
        raise ValueError("give both preds_occupied and target_occupied, or neither")
    if expected is not None and given != expected:
        raise ValueError(f"this metric was built with occupied={expected}: "
                         f"{'pass' if expected else 'do not pass'} preds_occupied and target_occupied")


def _occupancy_update(
    preds: Tensor,
    target: Tensor,
    cell_size: float,
    mask: Tensor | None = None,
    preds_occupied: Tensor | None = None,
    target_occupied: Tensor | None = None,
    threshold: float = 0.5,
    normalize: bool = True,
) -> dict[str, Tensor]:
    """Checks, then per-map rates: {"free_precision", ..., "free_iou"[, "occupied_*", "mean_iou"], "map_accuracy"}."""
    _check_options(threshold, cell_size)
    p, g, mask = prepare_maps(preds, target, mask, normalize)
    valid = torch.ones_like(p, dtype=torch.bool) if mask is None else mask
    free = _rates(p >= threshold, g >= threshold, valid)
    out = {f"free_{k}": free[k] for k in RATES}
    tp = free["tp"]
    check_occupied_args(preds_occupied, target_occupied)
    if preds_occupied is not None:
        po, go, _ = prepare_maps(preds_occupied, target_occupied, mask, normalize)
        if po.shape != p.shape:
            raise ValueError(f"occupied maps have shape {tuple(po.shape)}, free maps {tuple(p.shape)}")
        occ = _rates(po >= threshold, go >= threshold, valid)
        out.update({f"occupied_{k}": occ[k] for k in RATES})
        out["mean_iou"] = (free["iou"] + occ["iou"]) / 2
        tp = tp + occ["tp"]
    out["map_accuracy"] = tp * cell_size**2
    return out


def _occupancy_compute(values: dict[str, Tensor], reduction: str = "mean") -> dict[str, Tensor]:
    """Per-map values {key: (B,)} -> means over maps (0-dim each) or the values (``reduction="none"``)."""
    return {k: reduce_maps(v, reduction) for k, v in values.items()}  # rates are never NaN (0 for 0/0)


def occupancy_keys(occupied: bool) -> tuple[str, ...]:
    """The output names of the occupancy metrics, with or without the occupied channel."""
    keys = [f"free_{k}" for k in RATES]
    if occupied:
        keys += [f"occupied_{k}" for k in RATES] + ["mean_iou"]
    return (*keys, "map_accuracy")


def occupancy_metrics(
    preds: Tensor,
    target: Tensor,
    cell_size: float,
    mask: Tensor | None = None,
    preds_occupied: Tensor | None = None,
    target_occupied: Tensor | None = None,
    threshold: float = 0.5,
    normalize: bool = True,
    reduction: str = "mean",
) -> dict[str, Tensor]:
    """OccAnt-style free-space (and occupied) precision, recall, F1, IoU and map accuracy (m**2).

    Args:
        preds, target: (B, H, W) free-space maps, real, any range (mat2gray per map unless ``normalize=False``,
            then in [0, 1]); a cell is free when its value >= ``threshold``.
        cell_size: cell side in metres (e.g. 0.48 for the authors' 32 x 32 maps); map accuracy is in m**2.
        mask: optional (B, H, W) bool; cells outside it count for nothing.
        preds_occupied, target_occupied: optional (B, H, W) occupied-space maps (where the GT has them).
        threshold: in [0, 1]. reduction: "mean" (over maps, 0-dim each) or "none" ((B,) each).

    Returns:
        dict of float64: "free_precision", "free_recall", "free_f1", "free_iou" in [0, 1], the same with
        "occupied_" and "mean_iou" when occupied maps are given, and "map_accuracy" in m**2.

    >>> import torch
    >>> g = torch.tensor([[[1.0, 1.0], [0.0, 0.0]]])
    >>> p = torch.tensor([[[1.0, 0.0], [1.0, 0.0]]])
    >>> {k: float(v) for k, v in occupancy_metrics(p, g, cell_size=0.5).items()}
    {'free_precision': 0.5, 'free_recall': 0.5, 'free_f1': 0.5, 'free_iou': 0.3333333333333333, 'map_accuracy': 0.25}
    """
    values = _occupancy_update(preds, target, cell_size, mask, preds_occupied, target_occupied, threshold, normalize)
    return _occupancy_compute(values, reduction)


class OccupancyMapMetrics(PerMapMetric):
    """OccAnt-style map quality averaged over maps, each with its ddof=1 std.

    ``update(preds, target, mask=None, preds_occupied=None, target_occupied=None)``: (B, H, W) each; the occupied
    pair is required when ``occupied=True`` and refused otherwise.
    ``compute()``: {key: mean, key_std, key_nan_count} for the keys of ``occupancy_keys(occupied)``, and "count".

    >>> import torch
    >>> m = OccupancyMapMetrics(cell_size=0.5)
    >>> m.update(torch.tensor([[[1.0, 0.0], [1.0, 0.0]]]), torch.tensor([[[1.0, 1.0], [0.0, 0.0]]]))
    >>> float(m.compute()["free_iou"])
    0.3333333333333333
    """

    is_differentiable = False
    higher_is_better = True

    def __init__(self, cell_size: float, threshold: float = 0.5, occupied: bool = False, normalize: bool = True,
                 **kwargs) -> None:
        _check_options(threshold, cell_size)
        super().__init__(keys=occupancy_keys(occupied), **kwargs)
        self.cell_size, self.threshold, self.occupied, self.normalize = cell_size, threshold, occupied, normalize

    def update(self, preds: Tensor, target: Tensor, mask: Tensor | None = None,
               preds_occupied: Tensor | None = None, target_occupied: Tensor | None = None) -> None:
        """preds, target (and the occupied pair): (B, H, W); mask: optional (B, H, W) bool."""
        check_occupied_args(preds_occupied, target_occupied, self.occupied)
        self._accumulate(_occupancy_update(preds, target, self.cell_size, mask, preds_occupied, target_occupied,
                                           self.threshold, self.normalize))
