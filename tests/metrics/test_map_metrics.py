"""The paper's MSE, correlation and MI against numpy / scipy / scikit-learn oracles, with masks and aggregation."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.stats import pearsonr
from sklearn.metrics import mutual_info_score
from sklearn.preprocessing import minmax_scale

from esm_lit.metrics import (MapCorrelation, MapMSE, MapMutualInformation, map_correlation, map_mse,
                             map_mutual_information)


def _scaled(x: torch.Tensor, keep: np.ndarray | None = None) -> np.ndarray:
    """Oracle normalisation of one map's (valid) cells: sklearn min-max scaling, flat."""
    v = x.numpy().reshape(-1)
    return minmax_scale(v if keep is None else v[keep.reshape(-1)])


def _oracle(p: np.ndarray, g: np.ndarray) -> tuple[float, float, float]:
    levels_p, levels_g = np.floor(255 * p + 0.5).astype(int), np.floor(255 * g + 0.5).astype(int)  # x >= 0
    return (float(np.mean((p - g) ** 2)), float(pearsonr(p, g)[0]),
            mutual_info_score(levels_p, levels_g) / math.log(2))


@pytest.mark.parametrize("kind", ["structured", "random"])
def test_per_map_values_match_oracles(maps, kind):
    if kind == "structured":
        preds, target = maps
    else:
        g = torch.Generator().manual_seed(5)
        preds = torch.randn(5, 32, 32, generator=g) * 4 - 1
        target = torch.rand(5, 32, 32, generator=g) ** 3
    mse = map_mse(preds, target, reduction="none")
    cor = map_correlation(preds, target, reduction="none")
    mi = map_mutual_information(preds, target, reduction="none")
    for i in range(preds.shape[0]):
        p, g_ = _scaled(preds[i].double()), _scaled(target[i].double())
        want = _oracle(p, g_)
        assert float(mse[i]) == pytest.approx(want[0], abs=1e-12)
        assert float(cor[i]) == pytest.approx(np.corrcoef(p, g_)[0, 1], abs=1e-12)
        assert float(cor[i]) == pytest.approx(want[1], abs=1e-12)
        assert float(mi[i]) == pytest.approx(want[2], abs=1e-10)


def test_mask_equals_computing_on_the_valid_cells_only(maps):
    preds, target = maps
    g = torch.Generator().manual_seed(7)
    mask = torch.rand(preds.shape, generator=g) > 0.3
    values = [f(preds, target, mask, reduction="none") for f in (map_mse, map_correlation, map_mutual_information)]
    for i in range(preds.shape[0]):
        keep = mask[i].numpy()
        want = _oracle(_scaled(preds[i], keep), _scaled(target[i], keep))
        for v, w in zip(values, want):
            assert float(v[i]) == pytest.approx(w, abs=1e-10)


def test_identical_and_affinely_related_maps(maps):
    _, target = maps
    assert torch.allclose(map_mse(3 * target + 1, target, reduction="none"), torch.zeros(6, dtype=torch.float64))
    assert torch.allclose(map_correlation(3 * target + 1, target, reduction="none"),
                          torch.ones(6, dtype=torch.float64))
    assert float(map_correlation(-target, target)) == pytest.approx(-1.0)


def test_normalize_false_uses_raw_values():
    p = torch.tensor([[[0.0, 0.2], [0.0, 0.4]]], dtype=torch.float64)
    g = torch.tensor([[[0.0, 1.0], [0.0, 1.0]]], dtype=torch.float64)
    assert float(map_mse(p, g, normalize=False)) == pytest.approx((0.8**2 + 0.6**2) / 4)
    assert float(map_mse(p, g)) == pytest.approx(0.5**2 / 4)


def test_constant_map_gives_nan_correlation_counted_and_skipped(maps):
    preds, target = maps
    preds = preds.clone()
    preds[2] = 0.0  # an empty prediction, e.g. the recurrent memory at t = 0
    m = MapCorrelation()
    m.update(preds, target)
    out = m.compute()
    r = map_correlation(preds, target, reduction="none")
    assert torch.isnan(r[2]) and int(torch.isnan(r).sum()) == 1
    assert int(out["cor_nan_count"]) == 1 and int(out["count"]) == 6
    assert float(out["cor"]) == pytest.approx(float(np.nanmean(r.numpy())))
    assert float(out["cor_std"]) == pytest.approx(float(np.nanstd(r.numpy(), ddof=1)))
    # the other metrics are defined on constant maps: mat2gray leaves 0 at 0, MI is 0
    assert float(map_mutual_information(preds, target, reduction="none")[2]) == 0.0
    assert float(map_mse(preds, target, reduction="none")[2]) == pytest.approx(float((mat := target[2]).sub(
        mat.min()).div(mat.max() - mat.min()).pow(2).mean()))


@pytest.mark.parametrize("cls, fn, key", [(MapMSE, map_mse, "mse"), (MapCorrelation, map_correlation, "cor"),
                                          (MapMutualInformation, map_mutual_information, "mi")])
def test_class_accumulates_batches_to_mean_and_ddof1_std(maps, cls, fn, key):
    preds, target = maps
    m = cls()
    m.update(preds[:2], target[:2])
    m.update(preds[2:], target[2:])
    out = m.compute()
    v = fn(preds, target, reduction="none").numpy()
    assert float(out[key]) == pytest.approx(float(v.mean()), abs=1e-12)
    assert float(out[key + "_std"]) == pytest.approx(float(v.std(ddof=1)), abs=1e-12)
    assert int(out["count"]) == 6 and int(out[key + "_nan_count"]) == 0
    m.reset()
    m.update(preds[:1], target[:1])
    assert math.isnan(float(m.compute()[key + "_std"]))  # ddof=1 of one map is undefined, not 0


def test_float32_inputs_give_the_float64_result(maps):
    preds, target = maps
    p32, t32 = preds.float(), target.float()
    assert float(map_mse(p32, t32)) == pytest.approx(float(map_mse(p32.double(), t32.double())), abs=0)


def test_mse_and_correlation_are_differentiable(maps):
    preds, target = maps
    preds = preds.clone().requires_grad_(True)
    (map_mse(preds, target) - map_correlation(preds, target)).backward()
    assert preds.grad is not None and torch.isfinite(preds.grad).all() and preds.grad.abs().sum() > 0
    assert MapMSE.is_differentiable and not MapMutualInformation.is_differentiable
    assert MapMSE.higher_is_better is False and MapCorrelation.higher_is_better and MapMSE.full_state_update is False
