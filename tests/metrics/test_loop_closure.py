"""Loop closure: candidate gating vs a brute-force oracle, modern PR/ROC numbers vs scikit-learn, the authors' protocol
vs a NumPy re-statement of it."""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import torch
from sklearn.metrics import average_precision_score, precision_recall_curve, roc_auc_score

from esm_lit.metrics import (LoopClosurePR, admissible_pairs, authors_pr_curve, authors_thresholds, average_precision,
                             hazen_quantile, loop_closure_labels, loop_closure_pr, loop_closure_scores, pr_curve,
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


def _hazen_exact(x: np.ndarray, k: int, n_t: int) -> Fraction:
    """MATLAB / Hazen quantile of x at p = k / n_t in exact rational arithmetic: position N p - 1/2 (0-based),
    clamped to [0, N - 1], linear between the neighbouring order statistics."""
    xs = sorted(Fraction(float(v)) for v in x)
    n = len(xs)
    pos = min(max(Fraction(n * k, n_t) - Fraction(1, 2), Fraction(0)), Fraction(n - 1))
    lo = math.floor(pos)
    return xs[lo] + (pos - lo) * (xs[min(lo + 1, n - 1)] - xs[lo])


def _authors_numpy(scores: np.ndarray, labels: np.ndarray):
    """The authors' protocol (authors_code.md §5.3) restated with NumPy, thresholds from the exact quantiles."""
    n_t = min(np.unique(scores).size, 100)
    th = np.array([scores.min()] + [float(_hazen_exact(scores, k, n_t)) for k in range(1, n_t)])
    th = np.unique(th)[::-1]
    pred = scores[None, :] >= th[:, None]
    tp = (pred & labels[None, :]).sum(1)
    return th, tp / pred.sum(1), tp / labels.sum()


@pytest.mark.parametrize("seed, n, ties", [(3, 300, False), (4, 80, True), (5, 500, False), (6, 150, False)])
def test_authors_protocol_matches_numpy_restatement(seed, n, ties):
    s, y = _scores_labels(seed, n=n, ties=ties)
    th, p, r = authors_pr_curve(s, y)
    wth, wp, wr = _authors_numpy(s.numpy(), y.numpy())
    np.testing.assert_array_equal(th.numpy(), wth)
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


@pytest.mark.parametrize("n, n_t, ties", [(150, 100, False), (21, 14, False), (500, 100, True), (97, 40, True),
                                          (3, 3, False), (1, 1, False)])
def test_hazen_quantile_from_integers_is_exact(n, n_t, ties):
    rng = np.random.default_rng(n)
    x = rng.random(n) * 7 - 2
    x = np.round(x, 1) if ties else x
    k = np.arange(0, n_t + 1)
    got = hazen_quantile(torch.tensor(x), torch.tensor(k), denominator=n_t).tolist()
    want = [_hazen_exact(x, int(i), n_t) for i in k]
    assert got == [float(w) for w in want]  # the exact value rounded once, bit for bit
    on_sample = [g for g, w in zip(got, want) if w in {Fraction(float(v)) for v in x}]
    assert all(g in set(x.tolist()) for g in on_sample)  # a quantile that is a sample is that sample


def test_exact_quantile_points_keep_the_score_on_the_threshold():
    """150 distinct scores, 100 thresholds: p = k / 100 with k odd falls on a score. The float position lands 1 ulp
    above for some of them (which dropped that score from the frames predicted positive); the integer one does not."""
    x = torch.arange(150, dtype=torch.float64) / 10
    n_t = 100
    on = [k for k in range(1, n_t) if Fraction(150 * k, n_t) - Fraction(1, 2) == int(150 * k / n_t - 0.5)]
    assert len(on) == 50
    exact = hazen_quantile(x, torch.tensor(on), denominator=n_t)
    floats = hazen_quantile(x, torch.tensor(on, dtype=torch.float64) / n_t)
    want = torch.tensor([float(_hazen_exact(x.numpy(), k, n_t)) for k in on], dtype=torch.float64)
    assert torch.equal(exact, want) and bool(torch.isin(exact, x).all())
    assert bool((floats > want).any())  # the bug this guards against
    th = authors_thresholds(x)
    assert bool(torch.isin(want, th).all())
    labels = torch.zeros(150, dtype=torch.bool)
    labels[::7] = True
    th, p, r = authors_pr_curve(x, labels)
    for t, prec, rec in zip(th.tolist(), p.tolist(), r.tolist()):
        chosen = x >= t  # every score on a threshold counts as predicted positive
        assert prec == float(labels[chosen].double().mean()) and rec == float(labels[chosen].sum()) / 22


def test_hazen_quantile_refuses_bad_numerators():
    x = torch.arange(4.0)
    with pytest.raises(ValueError, match="integer numerators"):
        hazen_quantile(x, torch.tensor([0.5]), denominator=2)
    with pytest.raises(ValueError, match="outside"):
        hazen_quantile(x, torch.tensor([3]), denominator=2)
    with pytest.raises(ValueError, match="denominator"):
        hazen_quantile(x, torch.tensor([1]), denominator=0)
    with pytest.raises(ValueError, match="empty"):
        hazen_quantile(torch.zeros(0), torch.tensor([1]), denominator=2)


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
