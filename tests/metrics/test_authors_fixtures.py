"""Against the authors' released results (../shared/fixtures/authors): world-16 loop closure and Figure 5."""
from __future__ import annotations

import csv

import numpy as np
import pytest
import scipy.io as sio
import torch

from esm_lit.evaluation.curves import read_curves_csv, write_curves_csv
from esm_lit.metrics import aggregate_values, authors_pr_curve, loop_closure_pr, loop_closure_scores

# authors_code.md §5.4: (file, name in derived/pr_curves_w16.csv, AUC-PR, P @ R = 1, max P @ R >= 0.9)
METHODS = [("pred_loopclose_w16", "ESMN-triplet", 0.995, 0.918, 0.946),
           ("pred_BoW_w16", "BoW", 0.952, 0.683, 0.773),
           ("pred_Pixelwise_w16", "Pixelwise", 0.814, 0.156, 0.408)]


def _load(d, name, var):
    return torch.tensor(sio.loadmat(d / "DataForPlot" / f"{name}.mat")[var].ravel().astype(np.float64))


def _load2d(d, metric, suffix):
    """A Figure-5 matrix store{metric}{suffix}.mat: (sequences, 32) per-map values."""
    return torch.tensor(sio.loadmat(d / "DataForPlot" / f"store{metric}{suffix}.mat")[f"store{metric}"])


@pytest.mark.parametrize("name, _csv, auc, p_full, p90", METHODS)
def test_world16_reproduces_the_authors_numbers(authors_fixtures, name, _csv, auc, p_full, p90):
    labels = _load(authors_fixtures, "gt_loopclose_w16", "gt")
    assert labels.numel() == 500 and int(labels.sum()) == 56
    out = loop_closure_pr(_load(authors_fixtures, name, "pred"), labels)
    assert float(out["authors_pr_auc"]) == pytest.approx(auc, abs=0.005)
    assert float(out["authors_precision_at_full_recall"]) == pytest.approx(p_full, abs=0.005)
    assert float(out["authors_max_precision_at_recall_90"]) == pytest.approx(p90, abs=0.005)


@pytest.mark.parametrize("name, method, _a, _p, _q", METHODS)
def test_world16_per_threshold_points_match_the_derived_csv(authors_fixtures, name, method, _a, _p, _q):
    with (authors_fixtures / "derived" / "pr_curves_w16.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["method"] == method]
    labels = _load(authors_fixtures, "gt_loopclose_w16", "gt")
    th, p, r = authors_pr_curve(_load(authors_fixtures, name, "pred"), labels)
    assert th.numel() == len(rows)
    for key, got in (("threshold", th), ("precision", p), ("recall", r)):
        np.testing.assert_allclose(got.numpy(), [float(row[key]) for row in rows], rtol=0, atol=1e-6)


def test_time_gate_alone_reproduces_the_pixelwise_admissible_frames(authors_fixtures):
    pixelwise = _load(authors_fixtures, "pred_Pixelwise_w16", "pred")
    d = torch.rand(500, 500, generator=torch.Generator().manual_seed(0), dtype=torch.float64) + 0.01
    ours = loop_closure_scores(d, poses=None, kind="distance", recent_window=80)
    assert torch.equal(ours > 0, pixelwise > 0)  # frames 81..500: 420 frames
    esmn = _load(authors_fixtures, "pred_loopclose_w16", "pred")
    assert bool(((esmn > 0) <= (pixelwise > 0)).all())  # the spatial gate only removes frames


SERIES = {"ESMN(Maze)": "", "BiClassi(Maze)": "_thres_maze", "ESMN(Indoor)": "_B", "BiClassi(Indoor)": "_thres"}


def test_figure5_matrices_aggregate_to_the_derived_curves(authors_fixtures, tmp_path):
    want_series, want_chance = read_curves_csv(authors_fixtures / "derived" / "fig5_curves.csv")
    series, chance = {}, {}
    for metric in ("mse", "cor", "mi"):
        for label, suffix in SERIES.items():
            agg = aggregate_values(_load2d(authors_fixtures, metric, suffix))
            series.setdefault(label, {}).update({metric: agg["mean"], f"{metric}_std": agg["std"],
                                                 "count": agg["count"]})
        rnd = aggregate_values(_load(authors_fixtures, f"store{metric}_random", f"store{metric}")[:, None])
        chance[metric] = (float(rnd["mean"][0]), float(rnd["std"][0]), int(rnd["count"][0]))
    back, back_chance = read_curves_csv(write_curves_csv(tmp_path / "fig5.csv", series, chance=chance))
    for label, curves in want_series.items():
        for key, want in curves.items():
            np.testing.assert_allclose(back[label][key], want, rtol=0, atol=1.5e-6, err_msg=f"{label} {key}")
    for metric, want in want_chance.items():
        assert back_chance[metric] == pytest.approx(want, abs=1.5e-6)
    with (authors_fixtures / "derived" / "fig5_curves.csv").open() as f:
        for row in (r for r in csv.DictReader(f) if r["t"] == "all"):
            assert chance[row["metric"]][1] == pytest.approx(float(row["std_ddof1"]), abs=1.5e-6)
            assert chance[row["metric"]][2] == int(row["n_rows"])
    assert chance["mi"][0] == pytest.approx(0.7131, abs=1e-4) and chance["mse"][0] == pytest.approx(0.3206, abs=1e-4)

