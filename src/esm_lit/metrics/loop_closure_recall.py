"""Recall@k of loop closure, the place-recognition convention: of the queries that have a correct frame among
their admissible ones (the positives), the fraction for which a correct frame is among the k admissible frames the
describer finds most similar.

Inputs per episode, all (N, N) with [a, b] = memory frame a, query frame b: ``similarity`` (real, finite; higher is
more similar), ``admissible`` (bool, ``loop_closure_scores.admissible_pairs``) and ``correct`` (bool,
``loop_closure_scores.true_matches``). Ties in similarity rank the earlier frame first. Episodes pool by summing
hits and positives (``pooled_recall``).
"""
from __future__ import annotations

import torch
from torch import Tensor

from esm_lit.metrics._checks import _as_real, check_finite

#: the k of Figure 6's Recall@k
RECALL_KS: tuple[int, ...] = (1, 5)


def _check(similarity: Tensor, admissible: Tensor, correct: Tensor, ks: tuple[int, ...]) -> tuple[Tensor, ...]:
    similarity = _as_real(similarity, "similarity")
    n = similarity.shape[0] if similarity.ndim == 2 else -1
    if similarity.ndim != 2 or similarity.shape != (n, n):
        raise ValueError(f"similarity must be a square (N, N) tensor, got {tuple(similarity.shape)}")
    check_finite(similarity, "similarity")
    for name, m in (("admissible", admissible), ("correct", correct)):
        if tuple(m.shape) != (n, n) or m.dtype != torch.bool:
            raise ValueError(f"{name} must be a bool ({n}, {n}) tensor, got {m.dtype} {tuple(m.shape)}")
    if not ks or any(isinstance(k, bool) or not isinstance(k, int) or k < 1 for k in ks):
        raise ValueError(f"ks must be ints >= 1, got {ks!r}")
    return similarity.to(torch.float64), admissible, correct.to(admissible.device)


def recall_at_k_hits(similarity: Tensor, admissible: Tensor, correct: Tensor,
                     ks: tuple[int, ...] = RECALL_KS) -> tuple[Tensor, Tensor]:
    """Per query: (hits (N, len(ks)) bool, positive (N,) bool).

    positive[b]: some admissible frame is correct for b; hits[b, j]: b is positive and a correct frame is among
    its ks[j] most similar admissible frames (fewer when fewer are admissible).
    """
    similarity, admissible, correct = _check(similarity, admissible, correct, ks)
    good = admissible & correct
    positive = good.any(0)
    n = similarity.shape[0]
    if n == 0:
        return torch.zeros(0, len(ks), dtype=torch.bool), positive
    masked = torch.where(admissible, similarity, torch.full_like(similarity, -torch.inf))
    top = torch.argsort(masked, dim=0, descending=True, stable=True)[: min(max(ks), n)]  # (k_max, N) frames a
    found = torch.cumsum(good.gather(0, top).to(torch.int64), 0) > 0  # [j, b]: a correct frame in the top j + 1
    hits = torch.stack([found[min(k, n) - 1] for k in ks], 1) & positive[:, None]
    return hits, positive


def pooled_recall(hits: list[Tensor], positives: list[Tensor], ks: tuple[int, ...] = RECALL_KS) -> dict[str, float]:
    """{"recall@k": hits / positives over all episodes, ..., "n_with_match": positives}; recall NaN with none."""
    h = torch.cat([x.reshape(-1, len(ks)) for x in hits]) if hits else torch.zeros(0, len(ks), dtype=torch.bool)
    p = torch.cat([x.reshape(-1) for x in positives]) if positives else torch.zeros(0, dtype=torch.bool)
    n_pos = int(p.sum())
    out = {f"recall@{k}": (float(h[:, j].sum()) / n_pos if n_pos else float("nan")) for j, k in enumerate(ks)}
    return {**out, "n_with_match": n_pos}


def recall_at_k(similarity: Tensor, admissible: Tensor, correct: Tensor,
                ks: tuple[int, ...] = RECALL_KS) -> dict[str, float]:
    """Recall@k of one episode (module docstring): {"recall@1": ..., "recall@5": ..., "n_with_match": int}.

    >>> sim = torch.tensor([[0.0, 0.9, 0.2], [0.0, 0.0, 0.8], [0.0, 0.0, 0.0]])
    >>> adm = torch.tensor([[False, True, True], [False, False, True], [False, False, False]])
    >>> correct = torch.tensor([[False, True, True], [True, False, False], [True, False, False]])
    >>> recall_at_k(sim, adm, correct, ks=(1, 2))  # query 2: frame 1 (0.8, wrong) before frame 0 (0.2, right)
    {'recall@1': 0.5, 'recall@2': 1.0, 'n_with_match': 2}
    """
    hits, positive = recall_at_k_hits(similarity, admissible, correct, ks)
    return pooled_recall([hits], [positive], ks)
