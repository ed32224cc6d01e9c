"""Loop closure: candidate gating vs a brute-force oracle, modern PR/ROC numbers vs scikit-learn, the authors' protocol
vs a NumPy re-statement of it."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from sklearn.metrics import average_precision_score, precision_recall_curve, roc_auc_score

from esm_lit.metrics import (LoopClosurePR, admissible_pairs, authors_pr_curve, average_precision, hazen_quantile,
                             loop_closure_labels, loop_closure_pr, loop_closure_scores, pr_curve,
                             precision_at_full_recall, recall_at_full_precision, roc_auc)


def _scores_labels(seed: int, n: int = 300, ties: bool = False):
    rng = np.random.default_rng(seed)
    labels = rng.random(n) < 0.2
    scores = rng.normal(size=n) + 1.5 * labels
    if ties:
        scores = np.round(scores, 1)
    return torch.tensor(scores), torch.tensor(labels)


@pytest.mark.parametrize("seed, ties", [(0, False), (1, True), (2, True)])
def test_modern_numbers_match_sklearn_and_brute_force(seed, ties):
    s, y = _scores_labels(seed, ties=ties)
    sn, yn = s.numpy(), y.numpy()
    assert float(average_precision(s, y)) == pytest.approx(average_precision_score(yn, sn), abs=1e-12)
    assert float(roc_auc(s, y)) == pytest.approx(roc_auc_score(yn, sn), abs=1e-12)
    p, r, t = pr_curve(s, y)
    sp, sr, st = precision_recall_curve(yn, sn)
    for thr, prec, rec in zip(t.numpy(), p.numpy(), r.numpy()):
        j = np.flatnonzero(st == thr)
        assert j.size == 1 and sp[j[0]] == pytest.approx(prec) and sr[j[0]] == pytest.approx(rec)
    brute = [(yn[sn >= th].mean(), yn[sn >= th].sum() / yn.sum()) for th in np.unique(sn)]
    assert float(precision_at_full_recall(s, y)) == pytest.approx(max(p_ for p_, r_ in brute if r_ == 1.0))
    assert float(recall_at_full_precision(s, y)) == pytest.approx(max([r_ for p_, r_ in brute if p_ == 1.0] + [0]))


def test_recall_at_full_precision_is_zero_when_a_negative_scores_highest():
    s, y = torch.tensor([0.9, 0.8, 0.1]), torch.tensor([0, 1, 1])
    assert float(recall_at_full_precision(s, y)) == 0.0
    assert float(precision_at_full_recall(s, y)) == pytest.approx(2 / 3)


def _authors_numpy(scores: np.ndarray, labels: np.ndarray):
    """The authors' protocol (authors_code.md §5.3) restated with NumPy."""
    n_t = min(np.unique(scores).size, 100)
    th = np.concatenate([[scores.min()], np.quantile(scores, np.arange(1, n_t) / n_t, method="hazen")])
    th = np.unique(th)[::-1]
    pred = scores[None, :] >= th[:, None]
    tp = (pred & labels[None, :]).sum(1)
    return th, tp / pred.sum(1), tp / labels.sum()


@pytest.mark.parametrize("seed, n, ties", [(3, 300, False), (4, 80, True), (5, 500, False)])
def test_authors_protocol_matches_numpy_restatement(seed, n, ties):
    s, y = _scores_labels(seed, n=n, ties=ties)
    th, p, r = authors_pr_curve(s, y)
    wth, wp, wr = _authors_numpy(s.numpy(), y.numpy())
    np.testing.assert_allclose(th.numpy(), wth, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(p.numpy(), wp)
    np.testing.assert_array_equal(r.numpy(), wr)
    assert th.numel() <= 100
    out = loop_closure_pr(s, y)
    assert float(out["authors_pr_auc"]) == pytest.approx(np.trapezoid(np.r_[1.0, wp], np.r_[0.0, wr]), abs=1e-12)
    assert float(out["authors_precision_at_full_recall"]) == pytest.approx(wp[wr >= 1].max())


def test_hazen_quantile_matches_numpy():
    x = torch.tensor(np.random.default_rng(0).normal(size=37))
    p = torch.linspace(0, 1, 101, dtype=torch.float64)
    np.testing.assert_allclose(hazen_quantile(x, p).numpy(), np.quantile(x.numpy(), p.numpy(), method="hazen"),
                               rtol=0, atol=1e-12)


def _brute_scores(d, poses, kind, window, radius):
    n = d.shape[0]
    s = (d - d.min()) / (d.max() - d.min())
    sim = 1 - s if kind == "distance" else s
    out = np.zeros(n)
    for b in range(n):
        for a in range(b):
            if (b - a) ** 2 < window**2:
                continue
            if poses is not None and (poses[a, 0] - poses[b, 0]) ** 2 + (poses[a, 1] - poses[b, 1]) ** 2 >= radius**2:
                continue
            out[b] = max(out[b], sim[a, b])
    return out


@pytest.mark.parametrize("kind, gated", [("distance", True), ("similarity", True), ("distance", False)])
def test_scores_match_a_brute_force_loop(kind, gated):
    rng = np.random.default_rng(7)
    n = 60
    t = np.linspace(0, 2 * np.pi, n)
    poses = np.stack([3 * np.cos(t), 3 * np.sin(t), t], 1)  # a loop of radius 3 m back to the start
    d = rng.random((n, n)) * 5
    got = loop_closure_scores(torch.tensor(d), torch.tensor(poses) if gated else None, kind=kind, recent_window=10)
    want = _brute_scores(d, poses if gated else None, kind, 10, math.sqrt(10))
    np.testing.assert_allclose(got.numpy(), want, rtol=0, atol=1e-15)
    assert (got[:10] == 0).all()


def test_admissible_pairs_and_pose_labels():
    n = 200
    t = np.linspace(0, 2 * np.pi, n)
    poses = torch.tensor(np.stack([10 * np.cos(t), 10 * np.sin(t)], 1))  # 63 m loop, closes at the end
    ok = admissible_pairs(n, poses, recent_window=80)
    assert not ok.tril().any()
    labels = loop_closure_labels(poses, recent_window=80)
    assert labels[-5:].all() and not labels[:150].any()
    time_only = admissible_pairs(n, None, recent_window=80)
    assert int(time_only.any(0).sum()) == n - 80


def test_metric_class_equals_functional_over_batches():
    s, y = _scores_labels(9, ties=True)
    m = LoopClosurePR()
    for i in range(0, 300, 70):
        m.update(s[i:i + 70], y[i:i + 70].int())
    out, ref = m.compute(), loop_closure_pr(s, y)
    assert out.keys() == ref.keys()
    for k in ref:
        assert float(out[k]) == float(ref[k]), k
    with pytest.warns(UserWarning, match="before the ``update``"), pytest.raises(ValueError, match="before any"):
        LoopClosurePR().compute()
