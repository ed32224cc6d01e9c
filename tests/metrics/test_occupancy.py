"""OccAnt-style free/occupied precision, recall, F1, IoU and map accuracy against scikit-learn, per map."""
from __future__ import annotations

import pytest
import torch
from sklearn.metrics import f1_score, jaccard_score, precision_score, recall_score

from esm_lit.metrics import OccupancyMapMetrics, occupancy_keys, occupancy_metrics
from esm_lit.metrics._normalize import mat2gray

SKLEARN = {"precision": precision_score, "recall": recall_score, "f1": f1_score, "iou": jaccard_score}


def _sk(pred, gt, name):
    return SKLEARN[name](gt.ravel(), pred.ravel(), zero_division=0)


def test_free_space_rates_and_map_accuracy_match_sklearn(maps):
    preds, target = maps
    mask = torch.rand(preds.shape, generator=torch.Generator().manual_seed(1)) > 0.2
    out = occupancy_metrics(preds, target, cell_size=0.48, mask=mask, reduction="none")
    assert set(out) == set(occupancy_keys(False))
    for i in range(preds.shape[0]):
        keep = mask[i].numpy()
        p = (mat2gray(preds[i], mask[i]).numpy() >= 0.5)[keep]
        g = (mat2gray(target[i], mask[i]).numpy() >= 0.5)[keep]
        for name in SKLEARN:
            assert float(out[f"free_{name}"][i]) == pytest.approx(_sk(p, g, name), abs=1e-12)
        assert float(out["map_accuracy"][i]) == pytest.approx((p & g).sum() * 0.48**2)
    mean = occupancy_metrics(preds, target, cell_size=0.48, mask=mask)
    assert float(mean["free_iou"]) == pytest.approx(float(out["free_iou"].mean()))


def test_occupied_channel_mean_iou_and_accuracy_in_square_metres():
    free_gt = torch.tensor([[[1.0, 1.0, 0.0, 0.0]]])
    occ_gt = torch.tensor([[[0.0, 0.0, 1.0, 0.0]]])
    free_p = torch.tensor([[[1.0, 0.0, 0.0, 1.0]]])
    occ_p = torch.tensor([[[0.0, 0.0, 1.0, 0.0]]])
    out = occupancy_metrics(free_p, free_gt, cell_size=0.1, preds_occupied=occ_p, target_occupied=occ_gt)
    assert float(out["free_precision"]) == 0.5 and float(out["free_recall"]) == 0.5
    assert float(out["occupied_iou"]) == 1.0 and float(out["mean_iou"]) == pytest.approx((1 / 3 + 1) / 2)
    assert float(out["map_accuracy"]) == pytest.approx(2 * 0.01)  # 1 free + 1 occupied cell of 0.1 m


def test_zero_denominators_give_zero_like_occant():
    empty = torch.zeros(1, 4, 4)
    out = occupancy_metrics(empty, empty, cell_size=1.0)
    assert all(float(v) == 0.0 for v in out.values())


def test_threshold_and_normalize_options():
    p = torch.tensor([[[0.2, 0.4], [0.6, 0.0]]])
    g = torch.tensor([[[0.0, 1.0], [1.0, 0.0]]])
    raw = occupancy_metrics(p, g, cell_size=1.0, normalize=False, threshold=0.5)
    assert float(raw["free_recall"]) == 0.5  # only 0.6 is free before scaling
    scaled = occupancy_metrics(p, g, cell_size=1.0)  # mat2gray: 0.4 -> 0.667
    assert float(scaled["free_recall"]) == 1.0
    low = occupancy_metrics(p, g, cell_size=1.0, normalize=False, threshold=0.3)
    assert float(low["free_recall"]) == 1.0 and float(low["free_precision"]) == 1.0


def test_class_equals_functional_and_checks_the_occupied_contract(maps):
    preds, target = maps
    m = OccupancyMapMetrics(cell_size=0.24)
    m.update(preds[:3], target[:3])
    m.update(preds[3:], target[3:])
    out = m.compute()
    ref = occupancy_metrics(preds, target, cell_size=0.24, reduction="none")
    for key, v in ref.items():
        assert float(out[key]) == pytest.approx(float(v.mean()))
        assert float(out[key + "_std"]) == pytest.approx(float(v.std()))
    with pytest.raises(ValueError, match="occupied=False"):
        m.update(preds, target, preds_occupied=preds, target_occupied=target)
    with pytest.raises(ValueError, match="occupied=True"):
        OccupancyMapMetrics(cell_size=0.24, occupied=True).update(preds, target)
    with pytest.raises(ValueError, match="both"):
        occupancy_metrics(preds, target, cell_size=0.24, preds_occupied=preds)
    with pytest.raises(ValueError, match="cell_size"):
        OccupancyMapMetrics(cell_size=0.0)
    with pytest.raises(ValueError, match="threshold"):
        occupancy_metrics(preds, target, cell_size=1.0, threshold=1.5)
