"""Bad input is a ValueError that names the problem, never a silent number."""
from __future__ import annotations

import functools

import pytest
import torch

from esm_lit.metrics import (BinnedMapMutualInformation, LoopClosurePR, MapCorrelation, MapCurves, MapMSE,
                             MapMutualInformation, OccupancyMapMetrics, aggregate_values, authors_pr_curve,
                             binned_map_mutual_information, loop_closure_pr, loop_closure_scores, map_correlation,
                             map_curves, map_mse, map_mutual_information, mat2gray, occupancy_metrics, roc_auc)

MAP_FUNCTIONS = [map_mse, map_correlation, map_mutual_information, binned_map_mutual_information,
                 functools.partial(occupancy_metrics, cell_size=0.5)]
GOOD = torch.rand(2, 8, 8, generator=torch.Generator().manual_seed(0))


def _with(value, index=(0, 1, 1)):
    x = GOOD.clone()
    x[index] = value
    return x


@pytest.mark.parametrize("fn", MAP_FUNCTIONS)
@pytest.mark.parametrize("preds, target, match", [
    (GOOD, GOOD[:, :4], "shapes differ"),
    (GOOD[0], GOOD[0], r"shape \(B, H, W\)"),
    (GOOD[:0], GOOD[:0], "empty"),
    (_with(float("nan")), GOOD, "preds contains NaN or Inf"),
    (GOOD, _with(float("inf")), "target contains NaN or Inf"),
    (GOOD.numpy(), GOOD, "must be a torch.Tensor"),
])
def test_map_metrics_refuse_bad_maps(fn, preds, target, match):
    with pytest.raises(ValueError, match=match):
        fn(preds, target)


@pytest.mark.parametrize("fn", MAP_FUNCTIONS)
def test_masks_must_be_bool_same_shape_and_select_a_cell_per_map(fn):
    with pytest.raises(ValueError, match="bool"):
        fn(GOOD, GOOD, mask=torch.ones(2, 8, 8))
    with pytest.raises(ValueError, match="mask has shape"):
        fn(GOOD, GOOD, mask=torch.ones(2, 8, 7, dtype=torch.bool))
    empty = torch.ones(2, 8, 8, dtype=torch.bool)
    empty[1] = False
    with pytest.raises(ValueError, match="selects no cell in 1 map"):
        fn(GOOD, GOOD, mask=empty)


def test_unnormalised_values_outside_unit_interval_are_refused():
    with pytest.raises(ValueError, match=r"outside \[0, 1\] with normalize=False"):
        map_mutual_information(GOOD * 3, GOOD, normalize=False)


def test_bad_options_and_reductions():
    with pytest.raises(ValueError, match="reduction"):
        map_mse(GOOD, GOOD, reduction="sum")
    with pytest.raises(ValueError, match="num_bins"):
        BinnedMapMutualInformation(num_bins=1)
    with pytest.raises(ValueError, match="bias_correction"):
        binned_map_mutual_information(GOOD, GOOD, bias_correction="jackknife")
    with pytest.raises(ValueError, match="null must be"):
        BinnedMapMutualInformation(null="gaussian")
    with pytest.raises(ValueError, match="reference"):
        MapCurves(num_steps=3, cell_size=0.5, reference="first")
    with pytest.raises(ValueError, match="unknown curve metrics"):
        map_curves(GOOD[None], GOOD, cell_size=0.5, metrics=("ssim",))
    with pytest.raises(ValueError, match=r"\(B, T, H, W\)"):
        map_curves(GOOD, GOOD, cell_size=0.5)
    with pytest.raises(ValueError, match="target must have shape"):
        map_curves(GOOD[None], GOOD[None, :, :4], cell_size=0.5)


def test_class_update_refuses_what_the_functional_refuses():
    m = MapMSE()
    with pytest.raises(ValueError, match="NaN or Inf"):
        m.update(_with(float("nan")), GOOD)
    assert int(m.compute()["count"]) == 0  # nothing was accumulated from the bad batch


SCORES = torch.tensor([0.9, 0.5, 0.2, 0.1])


@pytest.mark.parametrize("scores, labels, match", [
    (SCORES, torch.tensor([1, 0, 2, 0]), "binary"),
    (SCORES, torch.tensor([1.0, 0.5, 0.0, 0.0]), "binary"),
    (SCORES, torch.tensor([1, 0, 1]), "lengths differ"),
    (torch.tensor([0.9, float("nan"), 0.2, 0.1]), torch.tensor([1, 0, 1, 0]), "scores contains NaN"),
    (torch.tensor([]), torch.tensor([]), "empty"),
    (SCORES[None], torch.tensor([[1, 0, 1, 0]]), "1-D"),
    (SCORES, torch.tensor([0, 0, 0, 0]), "no positive"),
])
def test_loop_closure_refuses_bad_scores_and_labels(scores, labels, match):
    for fn in (loop_closure_pr, authors_pr_curve):
        with pytest.raises(ValueError, match=match):
            fn(scores, labels)
    if match not in ("no positive",):
        with pytest.raises(ValueError, match=match):
            LoopClosurePR().update(scores, labels)


def test_roc_auc_needs_a_negative():
    with pytest.raises(ValueError, match="no negative"):
        roc_auc(SCORES, torch.ones(4))


def test_loop_closure_scores_refuse_bad_matrices_and_poses():
    with pytest.raises(ValueError, match="square"):
        loop_closure_scores(torch.rand(4, 5))
    with pytest.raises(ValueError, match="matrix contains NaN"):
        loop_closure_scores(torch.tensor([[0.0, float("nan")], [1.0, 0.0]]))
    with pytest.raises(ValueError, match="poses must have shape"):
        loop_closure_scores(torch.rand(4, 4), poses=torch.rand(3, 3))
    with pytest.raises(ValueError, match="kind"):
        loop_closure_scores(torch.rand(4, 4), kind="angle")
    with pytest.raises(ValueError, match="recent_window"):
        loop_closure_scores(torch.rand(4, 4), recent_window=-1)


def test_aggregate_values_refuses_empty_and_inf():
    with pytest.raises(ValueError, match="empty"):
        aggregate_values(torch.zeros(0, 3))
    with pytest.raises(ValueError, match="Inf"):
        aggregate_values(torch.tensor([1.0, float("inf")]))


def _overflowing(index=1):
    """(2, 8, 8) float64 maps whose map ``index`` holds 1e308 and -1e308: finite values, range max - min = inf."""
    x = GOOD.clone().to(torch.float64)
    x[index, 0, 0], x[index, 3, 5] = 1e308, -1e308
    return x


MAP_CLASSES = [MapMSE, MapCorrelation, MapMutualInformation, BinnedMapMutualInformation,
               functools.partial(OccupancyMapMetrics, cell_size=0.5)]


@pytest.mark.parametrize("fn", MAP_FUNCTIONS)
@pytest.mark.parametrize("side", ["preds", "target"])
def test_a_value_range_that_overflows_float64_is_refused_not_nan(fn, side):
    assert torch.isinf(_overflowing().amax() - _overflowing().amin())  # the premise: finite values, infinite range
    bad = {"preds": _overflowing(), "target": GOOD.to(torch.float64)}
    if side == "target":
        bad = {"preds": GOOD.to(torch.float64), "target": _overflowing()}
    with pytest.raises(ValueError, match=rf"{side}: the value range of 1 map\(s\) overflows float64.*index 1"):
        fn(bad["preds"], bad["target"])


@pytest.mark.parametrize("cls", MAP_CLASSES)
def test_metric_classes_refuse_an_overflowing_range_and_keep_nothing(cls):
    m = cls()
    with pytest.raises(ValueError, match="overflows float64"):
        m.update(_overflowing(), GOOD.to(torch.float64))
    m.update(GOOD, GOOD)
    assert int(m.compute()["count"]) == 2  # only the good batch was accumulated


def test_mat2gray_and_curves_refuse_an_overflowing_range():
    with pytest.raises(ValueError, match=r"x: the value range of 1 map\(s\) overflows float64"):
        mat2gray(_overflowing())
    mask = torch.ones(2, 8, 8, dtype=torch.bool)
    mask[1, 0, 0] = False  # the 1e308 cell is masked out: the valid range is finite and scales normally
    out = mat2gray(_overflowing(), mask)
    assert bool(torch.isfinite(out).all()) and float(out[1].max()) == 1.0
    with pytest.raises(ValueError, match="preds: the value range"):
        map_curves(_overflowing()[:, None], GOOD, cell_size=0.5)
    with pytest.raises(ValueError, match="matrix: the value range"):
        loop_closure_scores(torch.tensor([[0.0, 1e308], [-1e308, 0.0]], dtype=torch.float64))
