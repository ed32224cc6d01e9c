"""The two loop-closure label conventions (heading-free, view-overlap) and Recall@k.

Oracles: brute-force Python/numpy loops over a small hand-made set of poses and similarities (each pair's distance
and heading difference written out with math, no shared helper), and analytic cases: a perfect describer, a
revisit faced the other way, headings across the +-pi seam."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from esm_lit.metrics import (LABELS, admissible_pairs, average_precision, loop_closure_labels, pooled_recall,
                             precision_at_full_recall, recall_at_k, recall_at_k_hits, recall_labels, same_place,
                             true_matches)
from esm_lit.runtime.loop_closure import best_matches
from esm_lit.settings.loop_closure import LABEL_HEADING_DEG


def _poses(n: int = 14, seed: int = 0) -> np.ndarray:
    """(n, 3) poses on a 2.5 m square with random headings: many pairs within 1 m, in both conventions."""
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(0, 2.5, (n, 2)), rng.uniform(-math.pi, math.pi, n)]


def _same(p: np.ndarray, a: int, b: int, labels: str) -> bool:
    """Brute force: within 1 m, and for view overlap headings less than 45 degrees apart (the short way round)."""
    d = math.hypot(p[a, 0] - p[b, 0], p[a, 1] - p[b, 1])
    turn = abs(math.degrees(p[a, 2] - p[b, 2])) % 360.0
    turn = min(turn, 360.0 - turn)
    return d < 1.0 and (labels == "heading_free" or turn < 45.0)


def _admissible(p: np.ndarray, recent: int, gate_m: float) -> np.ndarray:
    n = len(p)
    return np.array([[a < b and b - a >= recent and math.hypot(*(p[a, :2] - p[b, :2])) < gate_m
                      for b in range(n)] for a in range(n)])


def test_the_45_degrees_are_the_settings_constant():
    assert LABEL_HEADING_DEG == 45.0 and LABELS == ("heading_free", "view_overlap")


@pytest.mark.parametrize("labels", LABELS)
def test_labels_and_recall_match_a_brute_force_oracle(labels):
    p = _poses()
    n, recent, ks = len(p), 3, (1, 2, 5)
    rng = np.random.default_rng(1)
    sim = rng.uniform(0, 1, (n, n))
    adm = _admissible(p, recent, 2.0)
    correct = np.array([[_same(p, a, b, labels) for b in range(n)] for a in range(n)])
    pt = torch.from_numpy(p)
    assert np.array_equal(true_matches(pt, labels).numpy(), correct)
    got_adm = admissible_pairs(n, pt, recent, 2.0)
    assert np.array_equal(got_adm.numpy(), adm)
    # place labels: some frame at least `recent` older is the same place (no spatial gate)
    place = [any(_same(p, a, b, labels) for a in range(b - recent + 1)) for b in range(n)]
    assert loop_closure_labels(pt, recent, 1.0, labels).tolist() == place
    # Recall@k: the positives have a correct admissible frame; a hit has one among the k most similar admissible
    positive, hits = [], []
    for b in range(n):
        cand = [a for a in range(n) if adm[a, b]]
        ranked = sorted(cand, key=lambda a: -sim[a, b])
        positive.append(any(correct[a, b] for a in cand))
        hits.append([positive[-1] and any(correct[a, b] for a in ranked[:k]) for k in ks])
    h, pos = recall_at_k_hits(torch.from_numpy(sim), got_adm, true_matches(pt, labels), ks)
    assert pos.tolist() == positive and h.tolist() == hits
    assert sum(positive) >= 3  # the case has positives to rank
    want = {f"recall@{k}": sum(x[j] for x in hits) / sum(positive) for j, k in enumerate(ks)}
    assert recall_at_k(torch.from_numpy(sim), got_adm, true_matches(pt, labels), ks) == {
        **{k: pytest.approx(v) for k, v in want.items()}, "n_with_match": sum(positive)}
    # "match" labels: the frame recalled (-1: none) is the same place
    recalled = np.array([max((a for a in range(n) if adm[a, b]), key=lambda a: sim[a, b], default=-1)
                         for b in range(n)])
    y = recall_labels(pt, torch.from_numpy(recalled), labels).tolist()
    assert y == [bool(r >= 0 and correct[r, b]) for b, r in enumerate(recalled)]
    assert sum(y) == sum(x[0] for x in hits)  # Recall@1 counts the queries whose best frame is correct


def test_a_neighbour_faced_the_other_way_is_a_positive_only_without_heading():
    # frame 0 and the query 3 stand 0.5 m apart facing opposite ways; frames 1, 2 are far away
    p = torch.tensor([[0.0, 0.0, math.pi / 2], [5.0, 0.0, 0.0], [9.0, 0.0, 0.0], [0.5, 0.0, -math.pi / 2]],
                     dtype=torch.float64)
    adm = admissible_pairs(4, p, recent_window=2, radius=3.0)
    sim = torch.rand(4, 4, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    for labels, want in (("heading_free", True), ("view_overlap", False)):
        _, pos = recall_at_k_hits(sim, adm, true_matches(p, labels))
        assert bool(pos[3]) is want
        assert bool(loop_closure_labels(p, 2, 1.0, labels)[3]) is want
        assert bool(recall_labels(p, torch.tensor([-1, -1, -1, 0]), labels)[3]) is want


def test_headings_wrap_across_the_pi_seam():
    a = torch.tensor([0.0, 0.0, math.radians(179.0)], dtype=torch.float64)
    b = torch.tensor([[0.2, 0.0, math.radians(-179.0)], [0.2, 0.0, math.radians(134.5)],
                      [0.2, 0.0, math.radians(133.5)]], dtype=torch.float64)
    assert same_place(a, b, "view_overlap").tolist() == [True, True, False]  # 2, 44.5 and 45.5 degrees apart
    assert same_place(a, b, "heading_free").tolist() == [True, True, True]


def test_a_perfect_describer_has_recall_1_and_ap_1():
    p = _poses(40, seed=3)
    n, recent = len(p), 5
    for labels in LABELS:
        correct = true_matches(torch.from_numpy(p), labels)
        adm = admissible_pairs(n, torch.from_numpy(p[:, :2]), recent, 3.0)
        sim = correct.double()  # 1 for the same place, 0 for any other
        s, m = best_matches(sim.numpy(), p[:, :2], 3.0, recent)
        y = recall_labels(torch.from_numpy(p), torch.from_numpy(m), labels)
        r = recall_at_k(sim, adm, correct, (1, 5))
        assert r["n_with_match"] > 3 and r["recall@1"] == 1.0 and r["recall@5"] == 1.0
        gated = torch.from_numpy(m >= 0)
        s_g, y_g = torch.from_numpy(s)[gated], y[gated]
        assert 0 < int(y_g.sum()) < len(y_g)  # both classes among the gated frames
        assert float(average_precision(s_g, y_g)) == 1.0 and float(precision_at_full_recall(s_g, y_g)) == 1.0


def test_recall_pools_episodes_by_summing_hits_and_positives():
    h1, p1 = torch.tensor([[True, True], [False, True]]), torch.tensor([True, True])
    h2, p2 = torch.tensor([[False, False], [False, False]]), torch.tensor([True, False])
    assert pooled_recall([h1, h2], [p1, p2]) == {"recall@1": 1 / 3, "recall@5": 2 / 3, "n_with_match": 3}
    assert math.isnan(pooled_recall([h2[1:]], [p2[1:]])["recall@1"])  # no positive: NaN, not 0


def test_bad_input_names_the_problem():
    p = torch.zeros(3, 2, dtype=torch.float64)
    with pytest.raises(ValueError, match="labels='nearby'"):
        true_matches(p, "nearby")
    with pytest.raises(ValueError, match="needs poses"):
        true_matches(p, "view_overlap")  # no heading column
    with pytest.raises(ValueError, match="max_heading_deg"):
        same_place(torch.zeros(3), torch.zeros(3), "view_overlap", max_heading_deg=0.0)
    with pytest.raises(ValueError, match="recalled"):
        recall_labels(torch.zeros(3, 3), torch.tensor([0, 5, -1]))
    adm = torch.zeros(3, 3, dtype=torch.bool)
    with pytest.raises(ValueError, match="ks"):
        recall_at_k_hits(torch.zeros(3, 3), adm, adm, ks=(0,))
    with pytest.raises(ValueError, match="correct must be a bool"):
        recall_at_k_hits(torch.zeros(3, 3), adm, torch.zeros(3, 3))
