"""Input checks shared by the map and loop-closure metrics: every problem is a ValueError that names it."""
from __future__ import annotations

import torch
from torch import Tensor


def _as_real(x: object, name: str) -> Tensor:
    if not isinstance(x, Tensor):
        raise ValueError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    if x.is_complex():
        raise ValueError(f"{name} must be real, got dtype {x.dtype}")
    return x


def check_finite(x: Tensor, name: str) -> None:
    """ValueError if ``x`` holds NaN or Inf, with how many."""
    if x.is_floating_point():
        bad = ~torch.isfinite(x)
        if bool(bad.any()):
            raise ValueError(f"{name} contains NaN or Inf ({int(bad.sum())} of {x.numel()} values)")


def check_mask(mask: Tensor | None, shape: torch.Size, name: str = "mask") -> Tensor | None:
    """A bool validity mask of ``shape`` with at least one valid cell per map (last two dims); None passes."""
    if mask is None:
        return None
    if not isinstance(mask, Tensor) or mask.dtype != torch.bool:
        raise ValueError(f"{name} must be a bool tensor, got {getattr(mask, 'dtype', type(mask).__name__)}")
    if mask.shape != shape:
        raise ValueError(f"{name} has shape {tuple(mask.shape)} but the maps have shape {tuple(shape)}")
    empty = ~mask.flatten(-2).any(-1)
    if bool(empty.any()):
        idx = torch.nonzero(empty.flatten()).flatten()[:5].tolist()
        raise ValueError(f"{name} selects no cell in {int(empty.sum())} map(s), e.g. flat map index {idx}")
    return mask


def check_maps(
    preds: Tensor, target: Tensor, mask: Tensor | None = None, *, normalize: bool = True
) -> tuple[Tensor, Tensor, Tensor | None]:
    """Check a batch of map pairs and return them as float64.

    preds, target: (B, H, W) real, finite; B, H, W >= 1. mask: (B, H, W) bool or None.
    With ``normalize=False`` values must already lie in [0, 1].
    """
    preds, target = _as_real(preds, "preds"), _as_real(target, "target")
    if preds.ndim != 3:
        raise ValueError(f"preds must have shape (B, H, W), got {tuple(preds.shape)}")
    if preds.shape != target.shape:
        raise ValueError(f"preds and target shapes differ: {tuple(preds.shape)} vs {tuple(target.shape)}")
    if preds.numel() == 0:
        raise ValueError(f"empty input: preds has shape {tuple(preds.shape)}")
    check_finite(preds, "preds")
    check_finite(target, "target")
    mask = check_mask(mask, preds.shape)
    preds, target = preds.to(torch.float64), target.to(torch.float64)
    if not normalize:
        for x, name in ((preds, "preds"), (target, "target")):
            if bool(((x < 0) | (x > 1)).any()):
                raise ValueError(f"{name} has values outside [0, 1] with normalize=False "
                                 f"(min {float(x.min()):.4g}, max {float(x.max()):.4g})")
    return preds, target, mask


def check_scores_labels(scores: Tensor, labels: Tensor) -> tuple[Tensor, Tensor]:
    """Loop-closure inputs: scores (N,) finite real, labels (N,) binary ({0, 1} or bool). Returns float64, bool."""
    scores, labels = _as_real(scores, "scores"), _as_real(labels, "labels")
    if scores.ndim != 1 or labels.ndim != 1:
        raise ValueError(f"scores and labels must be 1-D (N,), got {tuple(scores.shape)} and {tuple(labels.shape)}")
    if scores.shape != labels.shape:
        raise ValueError(f"scores and labels lengths differ: {scores.numel()} vs {labels.numel()}")
    if scores.numel() == 0:
        raise ValueError("empty input: no scores")
    check_finite(scores, "scores")
    if labels.dtype != torch.bool:
        check_finite(labels, "labels")
        bad = (labels != 0) & (labels != 1)
        if bool(bad.any()):
            vals = torch.unique(labels[bad])[:5].tolist()
            raise ValueError(f"labels must be binary (0/1 or bool); found other values, e.g. {vals}")
    return scores.to(torch.float64), labels.to(torch.bool)


def require_both_classes(labels: Tensor, need_negative: bool = False) -> None:
    """ValueError when the positives (or, if asked, the negatives) needed by a curve are missing."""
    if not bool(labels.any()):
        raise ValueError("labels contain no positive: recall (and every precision-recall number) is undefined")
    if need_negative and bool(labels.all()):
        raise ValueError("labels contain no negative: the false-positive rate (ROC-AUC) is undefined")
