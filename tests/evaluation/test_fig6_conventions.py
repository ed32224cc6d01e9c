"""Figure 6 under both label conventions: its labels, the pose oracle, the pooled rows and the result keys.

Oracles: hand-made routes whose revisits face a known way, scipy's pairwise distances, and identities that hold
by construction (Recall@1 counts the queries whose best frame is correct, so Recall@1 x positives = the "match"
positives)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from esm_lit.evaluation.fig6 import frame_labels
from esm_lit.evaluation.fig6_conventions import (Pooled, episode_truth, metric_keys, pose_oracle_similarity, slug,
                                                 view_based_share)
from esm_lit.runtime.loop_closure import best_matches


def _out_and_back() -> np.ndarray:
    """x = 0..4 m and back (0.25 m steps): facing +x out, -x back; then out again facing +x."""
    out = np.arange(0, 4.25, 0.25)
    x = np.r_[out, out[::-1][1:], out[1:]]
    yaw = np.r_[np.zeros(len(out)), np.full(len(out) - 1, math.pi), np.zeros(len(out) - 1)]
    return np.stack([x, np.zeros_like(x), yaw], 1)


def test_match_labels_under_view_overlap_need_the_same_heading():
    pose = _out_and_back()
    n = len(pose)
    place = np.zeros(n, bool)
    m = np.full(n, -1)
    m[20], m[40] = 12, 8  # 20: x=3.0 back (facing -x) recalls x=3.0 out; 40: x=2.0 out again recalls x=2.0 out
    hf = frame_labels(pose, m, place, 1.0, "match", "heading_free")
    vo = frame_labels(pose, m, place, 1.0, "match", "view_overlap")
    assert hf[20] and hf[40] and not vo[20] and vo[40] and hf.sum() == 2 and vo.sum() == 1
    truth = episode_truth(pose, pose[:, :2], 3.0, 10, 1.0)
    # the way back revisits only views faced the other way: a place revisit without a view-overlap one
    assert truth.place["heading_free"][20] and not truth.place["view_overlap"][20]
    assert truth.place["view_overlap"][40]


def test_pose_oracle_is_distance_plus_weighted_wrapped_turn():
    pose = _out_and_back()[::5]
    d = cdist(pose[:, :2], pose[:, :2])
    np.testing.assert_allclose(pose_oracle_similarity(pose, 0.0), np.exp(-d))
    turn = np.where(np.abs(pose[:, None, 2] - pose[None, :, 2]) > 1, math.pi, 0.0)  # headings are 0 or pi
    np.testing.assert_allclose(pose_oracle_similarity(pose, 2.0), np.exp(-(d + 2.0 * turn)))


def test_pooled_rows_under_both_conventions():
    pose = _out_and_back()
    measured = pose[:, :2] + 0.05
    truth = episode_truth(pose, measured, 3.0, 10, 1.0)
    rows = {}
    for c in (0.0, 5.0):  # heading-free recognition, and a camera-like preference for the same heading
        sim = pose_oracle_similarity(pose, c)
        s, m = best_matches(sim, measured, 3.0, 10)
        for conv in ("heading_free", "view_overlap"):
            acc = Pooled()
            acc.add(s, m, frame_labels(pose, m, truth.place[conv], 1.0, "match", conv), sim, truth, conv)
            rows[c, conv] = acc.summary()
    for (c, conv), r in rows.items():
        assert r["recall@1"] * r["n_with_match"] == pytest.approx(r["n_positive"])
        assert r["recall@5"] >= r["recall@1"]
    assert rows[0.0, "heading_free"]["recall@1"] == 1.0 and rows[0.0, "heading_free"]["average_precision"] == 1.0
    assert rows[5.0, "view_overlap"]["recall@1"] == 1.0 and rows[5.0, "view_overlap"]["average_precision"] == 1.0
    assert rows[0.0, "view_overlap"]["n_with_match"] < rows[0.0, "heading_free"]["n_with_match"]
    assert rows[5.0, "heading_free"]["recall@1"] < 1.0  # on the way back it prefers a far view faced the same way
    share = view_based_share(rows[0.0, "heading_free"]["n_with_match"], rows[0.0, "view_overlap"]["n_with_match"])
    assert share == rows[0.0, "view_overlap"]["n_with_match"] / rows[0.0, "heading_free"]["n_with_match"] < 1.0


def test_result_keys():
    assert slug("PU") == "pu" and slug("BoW + sequence") == "bow+sequence" and slug("pose oracle c=2") == \
        "pose_oracle_c2"
    keys = metric_keys({"view_overlap": {"PU": {"recall@1": 0.5, "average_precision": 0.9, "n_frames": 3}}})
    assert keys == {"view_overlap/pu/recall@1": 0.5, "view_overlap/pu/average_precision": 0.9}
