"""Figure 6 under both label conventions (``metrics.loop_closure_scores.LABELS``), Recall@k and the pose-oracle
ceiling.

``"heading_free"``: a recalled frame is correct when it lies truly within ``label_radius_m`` (1 m) of the query (the
paper's convention, the paper comparison's); ``"view_overlap"``: also within 45 degrees of its heading
(``settings.loop_closure.LABEL_HEADING_DEG``; place recognition's convention). Per convention and describer:
AP, precision at 100 % recall (and the other ``metrics.loop_closure_pr`` numbers) over the gated frames, and
Recall@1 / Recall@5 (``metrics.loop_closure_recall``) over the queries with a correct admissible frame.

The pose oracle (docs/notes/2026-12-loop-closure-ceilings.md) is a describer that knows the true poses,
``similarity = exp(-(distance_m + c * |heading difference| rad))``: c = 0 recognises a place whichever way it is
faced (the best any describer can reach under the heading-free labels), c >= 2 prefers same-direction views as a
camera does. ``view-based recall ceiling``: the share of heading-free positives that also have a view-overlap
match, the most Recall@k a describer that only recognises overlapping views can reach under heading-free labels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from esm_lit.geometry import wrap_angle
from esm_lit.metrics.loop_closure_pr import loop_closure_pr
from esm_lit.metrics.loop_closure_recall import RECALL_KS, pooled_recall, recall_at_k_hits
from esm_lit.metrics.loop_closure_scores import LABELS, admissible_pairs, loop_closure_labels, true_matches

#: the pose oracle's heading weights c (metres per radian), as in the ceiling analysis
ORACLE_TURN_M: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0, 5.0)
#: the PR numbers of a table row, then Recall@k and the positives with a correct admissible frame
PR_KEYS = ("average_precision", "precision_at_full_recall", "recall_at_full_precision", "roc_auc",
           "authors_pr_auc", "authors_precision_at_full_recall")
RECALL_KEYS = tuple(f"recall@{k}" for k in RECALL_KS) + ("n_with_match",)
#: the flat result keys ``<labels>/<describer>/<metric>`` (``metric_keys``) carry these
HEADLINE = ("average_precision", "precision_at_full_recall", "recall@1", "recall@5")


@dataclass
class EpisodeTruth:
    """One episode's ground truth: admissible (T, T) bool of the scoring gate; per convention the same-place
    pairs ``correct`` (T, T) bool and the method-independent revisit labels ``place`` (T,) bool."""

    admissible: torch.Tensor
    correct: dict[str, torch.Tensor]
    place: dict[str, np.ndarray]


def episode_truth(pose: np.ndarray, gate_xy: np.ndarray | None, radius_m: float | None, recent_window: int,
                  label_radius_m: float) -> EpisodeTruth:
    """Truth of one episode: pose (T, 3) true (x, y, yaw); the gate on ``gate_xy`` (T, 2) metres within
    ``radius_m`` (None: recency only) and ``recent_window`` steps; labels within ``label_radius_m``."""
    p = torch.from_numpy(np.asarray(pose, dtype=np.float64))
    gate = None if gate_xy is None or radius_m is None else torch.from_numpy(np.array(gate_xy, np.float64))
    adm = admissible_pairs(len(p), gate, recent_window, radius_m if gate is not None else None)
    return EpisodeTruth(adm, {c: true_matches(p, c, label_radius_m) for c in LABELS},
                        {c: loop_closure_labels(p, recent_window, label_radius_m, c).numpy() for c in LABELS})


def pose_oracle_similarity(pose: np.ndarray, turn_m: float) -> np.ndarray:
    """(T, T) in (0, 1]: exp(-(|xy_a - xy_b| + turn_m * |wrap(yaw_a - yaw_b)|)) on the true poses (T, 3)."""
    p = np.asarray(pose, dtype=np.float64)
    dist = np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1)
    return np.exp(-(dist + turn_m * np.abs(wrap_angle(p[:, None, 2] - p[None, :, 2]))))


def oracle_name(turn_m: float) -> str:
    return f"pose oracle c={turn_m:g}"


@dataclass
class Pooled:
    """Per-episode pieces of one describer under one convention, pooled over episodes."""

    scores: list[np.ndarray] = field(default_factory=list)
    matches: list[np.ndarray] = field(default_factory=list)
    labels: list[np.ndarray] = field(default_factory=list)
    hits: list[torch.Tensor] = field(default_factory=list)
    positives: list[torch.Tensor] = field(default_factory=list)

    def add(self, scores: np.ndarray, matches: np.ndarray, labels: np.ndarray, similarity: np.ndarray,
            truth: EpisodeTruth, convention: str) -> None:
        """One episode: scores, matches (-1: none), labels (T,); similarity (T, T) that ranks the candidates."""
        self.scores.append(scores), self.matches.append(matches), self.labels.append(labels)
        h, p = recall_at_k_hits(torch.from_numpy(np.asarray(similarity, np.float64)), truth.admissible,
                                truth.correct[convention])
        self.hits.append(h), self.positives.append(p)

    def pooled(self, every_frame: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(scores, labels) of the gated frames of all episodes (every frame with ``every_frame``)."""
        s, y = np.concatenate(self.scores), np.concatenate(self.labels).astype(bool)
        if not every_frame:
            has = np.concatenate(self.matches) >= 0
            s, y = s[has], y[has]
        return s, y

    def summary(self, every_frame: bool = False) -> dict[str, float]:
        """PR numbers (NaN where the labels lack a class) and Recall@k; with n_frames, n_positive, positive_rate."""
        s, y = self.pooled(every_frame)
        return {**pr_or_nan(s, y), **pooled_recall(self.hits, self.positives),
                "n_frames": int(y.size), "n_positive": int(y.sum()), "positive_rate": float(y.mean()) if y.size
                else math.nan}


def pr_or_nan(s: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """``metrics.loop_closure_pr`` as floats; NaN for each number when y has no positive or no negative."""
    if not (y.any() and (~y).any()):
        return {k: math.nan for k in PR_KEYS}
    return {k: float(v) for k, v in loop_closure_pr(torch.from_numpy(s), torch.from_numpy(y)).items()}


def slug(name: str) -> str:
    """A describer's result-key name: "PU + sequence" -> "pu+sequence", "pose oracle c=2" -> "pose_oracle_c2"."""
    return name.lower().replace(" + ", "+").replace("=", "").replace(" ", "_")


def metric_keys(summaries: dict[str, dict[str, dict[str, float]]]) -> dict[str, float]:
    """Flat result keys ``<labels>/<describer slug>/<metric>`` (metric in ``HEADLINE``) of
    {labels: {describer: summary}}; e.g. ``view_overlap/pu/recall@1``."""
    return {f"{conv}/{slug(name)}/{k}": row[k] for conv, rows in summaries.items() for name, row in rows.items()
            for k in HEADLINE if k in row}


def view_based_share(positives_heading_free: int, positives_view_overlap: int) -> float:
    """View-overlap positives / heading-free positives (NaN with none): the view-based recall ceiling."""
    return positives_view_overlap / positives_heading_free if positives_heading_free else math.nan
