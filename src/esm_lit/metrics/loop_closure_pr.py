"""Loop-closure detection quality from per-query scores and binary labels: the modern PR/ROC summary.

Every distinct score is a threshold (predicted positive when score >= threshold), as in scikit-learn:
average precision ``AP = sum_k (R_k - R_{k-1}) P_k`` (step-wise area under PR, sklearn's definition), ROC-AUC
(trapezoidal, ties count 1/2), precision at 100 % recall (the paper's figure of merit), recall at 100 % precision
(the SLAM / DBoW2 convention). ``LoopClosurePR`` also reports the authors' numbers (loop_closure_authors.py).
"""
from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric
from torchmetrics.utilities.data import dim_zero_cat

from esm_lit.metrics._checks import check_scores_labels, require_both_classes
from esm_lit.metrics.loop_closure_authors import authors_loop_closure_pr


def _loop_closure_update(
    scores: Tensor, labels: Tensor, need_negative: bool = False
) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """Checks (>= 1 positive, and a negative if asked), then cumulative counts at each distinct threshold.

    Returns (thresholds descending, tp, fp, n_pos), the first three (K,) float64.
    """
    scores, labels = check_scores_labels(scores, labels)
    require_both_classes(labels, need_negative)
    order = torch.argsort(scores, descending=True, stable=True)
    s, y = scores[order], labels[order].to(torch.float64)
    tp, fp = torch.cumsum(y, 0), torch.cumsum(1.0 - y, 0)
    last = torch.ones_like(s, dtype=torch.bool)
    last[:-1] = s[1:] != s[:-1]
    return s[last], tp[last], fp[last], y.sum()


def pr_curve(scores: Tensor, labels: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Precision-recall curve. scores (N,) real finite; labels (N,) binary with >= 1 positive.

    Returns (precision, recall, thresholds), each (K,) float64 over the K distinct scores, thresholds descending.

    >>> p, r, t = pr_curve(torch.tensor([0.9, 0.8, 0.7, 0.1]), torch.tensor([1, 0, 1, 0]))
    >>> p.tolist(), r.tolist()
    ([1.0, 0.5, 0.6666666666666666, 0.5], [0.5, 0.5, 1.0, 1.0])
    """
    th, tp, fp, n_pos = _loop_closure_update(scores, labels)
    return tp / (tp + fp), tp / n_pos, th


def average_precision(scores: Tensor, labels: Tensor) -> Tensor:
    """AP = sum_k (R_k - R_{k-1}) P_k, R_0 = 0 (scikit-learn ``average_precision_score``); 0-dim in [0, 1]."""
    p, r, _ = pr_curve(scores, labels)
    return (torch.diff(r, prepend=torch.zeros(1, dtype=r.dtype)) * p).sum()


def precision_at_full_recall(scores: Tensor, labels: Tensor) -> Tensor:
    """Best precision among thresholds that recall every positive (= positives / frames scoring >= min positive)."""
    p, r, _ = pr_curve(scores, labels)
    return p[r >= 1.0].max()


def recall_at_full_precision(scores: Tensor, labels: Tensor) -> Tensor:
    """Best recall among thresholds with no false positive; 0 when the top-scoring frame is a negative."""
    p, r, _ = pr_curve(scores, labels)
    ok = p >= 1.0
    return r[ok].max() if bool(ok.any()) else torch.zeros((), dtype=torch.float64)


def roc_auc(scores: Tensor, labels: Tensor) -> Tensor:
    """Area under the ROC curve (trapezoidal from (0, 0), ties count 1/2), 0-dim; needs both classes."""
    _, tp, fp, n_pos = _loop_closure_update(scores, labels, need_negative=True)
    zero = torch.zeros(1, dtype=torch.float64)
    return torch.trapezoid(torch.cat([zero, tp / n_pos]), torch.cat([zero, fp / fp[-1]]))


def _loop_closure_compute(scores: Tensor, labels: Tensor) -> dict[str, Tensor]:
    """All the loop-closure numbers of ``loop_closure_pr``."""
    return {
        "average_precision": average_precision(scores, labels),
        "precision_at_full_recall": precision_at_full_recall(scores, labels),
        "recall_at_full_precision": recall_at_full_precision(scores, labels),
        "roc_auc": roc_auc(scores, labels),
        **authors_loop_closure_pr(scores, labels),
    }


def loop_closure_pr(scores: Tensor, labels: Tensor) -> dict[str, Tensor]:
    """Modern and authors' loop-closure numbers of scores (N,) real and labels (N,) binary (both classes needed).

    Returns 0-dim float64 in [0, 1]: "average_precision", "precision_at_full_recall", "recall_at_full_precision",
    "roc_auc", and the authors' "authors_pr_auc", "authors_precision_at_full_recall",
    "authors_max_precision_at_recall_50", "authors_max_precision_at_recall_90".

    >>> out = loop_closure_pr(torch.tensor([0.9, 0.8, 0.7, 0.1]), torch.tensor([1, 0, 1, 0]))
    >>> round(float(out["average_precision"]), 4), float(out["roc_auc"]), float(out["recall_at_full_precision"])
    (0.8333, 0.75, 0.5)
    """
    return _loop_closure_compute(scores, labels)


class LoopClosurePR(Metric):
    """Accumulates (score, label) pairs of query frames; ``compute()`` gives ``loop_closure_pr`` of all of them.

    ``update(scores, labels)``: scores (N,) real finite, labels (N,) binary (bool or 0/1).
    States are concatenated across processes (order does not matter: every number is threshold-based); a process
    that saw no data contributes nothing, and the result equals the one-process result on all the data.

    >>> m = LoopClosurePR()
    >>> m.update(torch.tensor([0.9, 0.8]), torch.tensor([1, 0]))
    >>> m.update(torch.tensor([0.7, 0.1]), torch.tensor([1, 0]))
    >>> float(m.compute()["precision_at_full_recall"])
    0.6666666666666666
    """

    is_differentiable = False
    higher_is_better = True
    full_state_update = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.add_state("scores", default=[], dist_reduce_fx="cat")
        self.add_state("labels", default=[], dist_reduce_fx="cat")

    def update(self, scores: Tensor, labels: Tensor) -> None:
        """scores, labels: (N,)."""
        scores, labels = check_scores_labels(scores, labels)
        self.scores.append(scores)
        self.labels.append(labels.to(torch.float64))  # 0/1 floats: every backend can gather them

    def sync(self, *args, **kwargs) -> None:
        """As ``Metric.sync``; a process that saw no data first holds an empty float64 (0,) state, so that every
        process gathers float64 (torchmetrics would fill the gap with the metric's default dtype, float32, and the
        gather across float32 and float64 states fails)."""
        for name in ("scores", "labels"):
            state = getattr(self, name)
            if isinstance(state, list) and not state:
                state.append(torch.zeros(0, dtype=torch.float64, device=self.device))
        super().sync(*args, **kwargs)

    def compute(self) -> dict[str, Tensor]:
        no_list = isinstance(self.scores, list) and not self.scores
        scores = torch.zeros(0) if no_list else dim_zero_cat(self.scores)  # one tensor after a DDP sync
        if scores.numel() == 0:
            raise ValueError("LoopClosurePR.compute() before any update: no scores (on any process)")
        return _loop_closure_compute(scores, dim_zero_cat(self.labels))
