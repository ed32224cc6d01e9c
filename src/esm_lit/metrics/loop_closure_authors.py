"""The authors' loop-closure precision-recall protocol (FEX ``prec_rec`` as called in authors_code.md §5.3).

thresholds = {min(score)} U {quantile(score, k / n_t), k = 1..n_t - 1} with n_t = min(#unique scores, 100) and
MATLAB's ``quantile`` (= NumPy ``method="hazen"``; positions k / n_t computed exactly, so a threshold that falls
on a score is that score), deduplicated and sorted descending; a frame is predicted positive
when score >= threshold; precision = TP / #predicted, recall = TP / #positives. The curve is plotted as
[0; recall] vs [1; precision] and its area is the trapezoidal AUC including that (0, 1) pseudo-point.
"""
from __future__ import annotations

import math
from fractions import Fraction

import torch
from torch import Tensor

from esm_lit.metrics._checks import check_scores_labels, require_both_classes


def hazen_quantile(x: Tensor, p: Tensor, denominator: int | None = None) -> Tensor:
    """Quantiles of x (N,) at probabilities p (K,) in [0, 1], MATLAB ``quantile`` / NumPy ``method="hazen"``.

    Piecewise-linear through the points ((i - 0.5) / N, x_(i)), constant beyond the first and last: (K,) float64.
    With ``denominator`` (an int >= 1), p holds integer numerators and the probabilities are ``p / denominator``
    exactly: the position ``N p - 1/2`` is then computed in integers, so a quantile that falls on a sample is that
    sample, bit for bit (float positions can land 1 ulp above it), and the others are the exact interpolation,
    rounded once.

    >>> p = torch.tensor([0.0, 0.25, 0.5, 0.6, 1.0], dtype=torch.float64)
    >>> hazen_quantile(torch.tensor([1.0, 2.0, 3.0, 4.0]), p).tolist()
    [1.0, 1.5, 2.5, 2.9, 4.0]
    >>> x = torch.arange(21, dtype=torch.float64) / 10  # p = 9 / 14 falls on x_(14) = 1.3
    >>> hazen_quantile(x, torch.tensor([9 / 14], dtype=torch.float64)).tolist()  # the float position: 1 ulp above
    [1.3000000000000003]
    >>> hazen_quantile(x, torch.tensor([9]), denominator=14).tolist()
    [1.3]
    """
    xs = torch.sort(x.to(torch.float64)).values
    n = xs.numel()
    if n == 0:
        raise ValueError("hazen_quantile of an empty tensor")
    if denominator is None:
        pos = (n * p.to(torch.float64) - 0.5).clamp(0, n - 1)
        lo = torch.floor(pos).long()
        hi = (lo + 1).clamp(max=n - 1)
        return xs[lo] + (pos - lo) * (xs[hi] - xs[lo])
    if isinstance(denominator, bool) or not isinstance(denominator, int) or denominator < 1:
        raise ValueError(f"denominator must be an int >= 1, got {denominator!r}")
    if p.is_floating_point() or p.is_complex():
        raise ValueError(f"with a denominator, p must hold integer numerators, got dtype {p.dtype}")
    pos = []
    for k in p.tolist():
        if not 0 <= k <= denominator:
            raise ValueError(f"probability {k}/{denominator} is outside [0, 1]")
        pos.append(min(max(Fraction(2 * n * k - denominator, 2 * denominator), Fraction(0)), Fraction(n - 1)))
    lo = [math.floor(q) for q in pos]  # position N k / d - 1/2, exactly
    a = xs[torch.tensor(lo, dtype=torch.long, device=xs.device)].tolist()
    b = xs[torch.tensor([min(i + 1, n - 1) for i in lo], dtype=torch.long, device=xs.device)].tolist()
    out = [ai if q == i else float(Fraction(ai) + (q - i) * (Fraction(bi) - Fraction(ai)))
           for q, i, ai, bi in zip(pos, lo, a, b)]
    return torch.tensor(out, dtype=torch.float64, device=xs.device)


def authors_thresholds(scores: Tensor, max_thresholds: int = 100) -> Tensor:
    """The authors' thresholds for scores (N,): (K,) float64, unique, descending, K <= max_thresholds."""
    n_t = min(int(torch.unique(scores).numel()), max_thresholds)
    th = torch.cat([scores.min().to(torch.float64).reshape(1),
                    hazen_quantile(scores, torch.arange(1, n_t), denominator=n_t).to(scores.device)])
    return torch.unique(th).flip(0)


def authors_pr_curve(scores: Tensor, labels: Tensor, max_thresholds: int = 100) -> tuple[Tensor, Tensor, Tensor]:
    """The authors' PR points. scores (N,) real, labels (N,) binary with >= 1 positive.

    Returns (thresholds, precision, recall), each (K,) float64, thresholds descending (recall non-decreasing).
    """
    scores, labels = check_scores_labels(scores, labels)
    require_both_classes(labels)
    th = authors_thresholds(scores, max_thresholds)
    predicted = scores[None, :] >= th[:, None]
    tp = (predicted & labels[None, :]).sum(1).to(torch.float64)
    return th, tp / predicted.sum(1), tp / labels.sum()


def authors_pr_auc(precision: Tensor, recall: Tensor) -> Tensor:
    """Trapezoidal area under [0; recall] vs [1; precision] (the authors' AUC), 0-dim float64."""
    x = torch.cat([torch.zeros(1, dtype=torch.float64), recall.to(torch.float64)])
    y = torch.cat([torch.ones(1, dtype=torch.float64), precision.to(torch.float64)])
    return torch.trapezoid(y, x)


def max_precision_at_recall(precision: Tensor, recall: Tensor, min_recall: float) -> Tensor:
    """max precision over the curve points with recall >= min_recall (NaN when none), 0-dim float64."""
    ok = recall >= min_recall
    return precision[ok].max() if bool(ok.any()) else torch.tensor(float("nan"), dtype=torch.float64)


def authors_loop_closure_pr(scores: Tensor, labels: Tensor, max_thresholds: int = 100) -> dict[str, Tensor]:
    """The authors' summary numbers (authors_code.md §5.4), 0-dim float64 each.

    {"authors_pr_auc", "authors_precision_at_full_recall", "authors_max_precision_at_recall_50",
    "authors_max_precision_at_recall_90"}.

    >>> s = torch.tensor([0.9, 0.8, 0.7, 0.1]); y = torch.tensor([1, 0, 1, 0])
    >>> {k: round(float(v), 4) for k, v in authors_loop_closure_pr(s, y).items()}  # doctest: +NORMALIZE_WHITESPACE
    {'authors_pr_auc': 0.7917, 'authors_precision_at_full_recall': 0.6667,
     'authors_max_precision_at_recall_50': 1.0, 'authors_max_precision_at_recall_90': 0.6667}
    """
    _, precision, recall = authors_pr_curve(scores, labels, max_thresholds)
    return {
        "authors_pr_auc": authors_pr_auc(precision, recall),
        "authors_precision_at_full_recall": max_precision_at_recall(precision, recall, 1.0),
        "authors_max_precision_at_recall_50": max_precision_at_recall(precision, recall, 0.5),
        "authors_max_precision_at_recall_90": max_precision_at_recall(precision, recall, 0.9),
    }
