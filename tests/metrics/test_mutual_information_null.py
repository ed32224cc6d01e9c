"""Why the binned, Miller-Madow-corrected MI: its random-map null is ~0 where the paper's 256-bin MI gives ~0.7 bits."""
from __future__ import annotations

import functools
import math

import numpy as np
import pytest
import torch
from sklearn.metrics import mutual_info_score

from esm_lit.metrics import (BinnedMapMutualInformation, binned_map_mutual_information,
                             binned_map_mutual_information_null, map_mutual_information, random_map_null,
                             shuffle_cells)
from esm_lit.metrics._normalize import mat2gray


@pytest.fixture(scope="module")
def independent(make_free_space_maps):
    """GT like the authors' (grey boundaries, ~10 % free) and independent uniform random predictions."""
    target = make_free_space_maps(48, seed=11, free_fraction=0.1)
    preds = torch.rand(target.shape, generator=torch.Generator().manual_seed(12), dtype=torch.float64)
    return preds, target


def test_null_of_the_paper_mi_is_large_and_of_the_binned_mi_near_zero(independent):
    preds, target = independent
    paper = float(map_mutual_information(preds, target))
    plugin2 = binned_map_mutual_information(preds, target, bias_correction="none", reduction="none")
    mm2 = binned_map_mutual_information(preds, target, reduction="none")
    mm256 = float(binned_map_mutual_information(preds, target, num_bins=256))
    assert 0.4 < paper < 1.2  # the authors' Chance: 0.713 +- 0.175 bits
    assert 0.0 < float(plugin2.mean()) < 0.003  # 2 x 2 plug-in bias ~ 1 / (2 n ln 2) = 0.0007 bits
    assert abs(float(mm2.mean())) < 3 * float(mm2.std()) / math.sqrt(mm2.numel()) + 1e-4
    assert abs(float(mm2.mean())) < 0.002
    assert mm256 > 0.3  # Miller-Madow alone cannot rescue 256 levels on 1024 cells: hence few bins


def test_binned_mi_detects_real_dependence_far_above_its_null(independent):
    _, target = independent
    noisy = target + 0.3 * torch.rand(target.shape, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    m = BinnedMapMutualInformation()
    m.update(noisy, target)
    out = m.compute()
    assert float(out["mi_binned"]) > 0.2
    assert abs(float(out["mi_binned_null"])) < 0.005
    assert int(out["count"]) == target.shape[0]


def test_binned_mi_matches_sklearn_and_the_miller_madow_formula(maps):
    preds, target = maps
    for bins in (2, 3, 8):
        plug = binned_map_mutual_information(preds, target, num_bins=bins, bias_correction="none", reduction="none")
        mm = binned_map_mutual_information(preds, target, num_bins=bins, reduction="none")
        for i in range(preds.shape[0]):
            a = np.minimum(np.floor(bins * mat2gray(preds[i]).numpy().ravel()), bins - 1).astype(int)
            b = np.minimum(np.floor(bins * mat2gray(target[i]).numpy().ravel()), bins - 1).astype(int)
            want = mutual_info_score(a, b) / math.log(2)
            assert float(plug[i]) == pytest.approx(want, abs=1e-12)
            m_a, m_b, m_ab = len(set(a)), len(set(b)), len(set(zip(a, b)))
            correction = (m_a + m_b - m_ab - 1) / (2 * a.size * math.log(2))
            assert float(mm[i]) == pytest.approx(want + correction, abs=1e-12)


def test_shuffle_keeps_each_histogram_and_masked_cells(maps):
    preds, _ = maps
    mask = torch.rand(preds.shape, generator=torch.Generator().manual_seed(0)) > 0.5
    out = shuffle_cells(preds, mask, num_draws=3, seed=4)
    assert out.shape == (3, *preds.shape)
    for d in range(3):
        assert torch.equal(out[d][~mask], preds[~mask])
        for i in range(preds.shape[0]):
            assert torch.equal(out[d, i][mask[i]].sort().values, preds[i][mask[i]].sort().values)
    assert not torch.equal(out[0], out[1])
    assert torch.equal(out, shuffle_cells(preds, mask, num_draws=3, seed=4))  # deterministic in the seed
    assert torch.equal(out[:, 2:], shuffle_cells(preds[2:], mask[2:], num_draws=3, seed=4))  # batch-split invariant


def test_random_map_null_shapes_modes_and_errors(maps):
    preds, target = maps
    metric = functools.partial(map_mutual_information, reduction="none")
    assert random_map_null(metric, target, preds, num_draws=2).shape == (2, 6)
    uniform = random_map_null(metric, target, mode="uniform", num_draws=2)
    assert uniform.shape == (2, 6) and bool((uniform > 0.2).all())
    null = binned_map_mutual_information_null(preds, target, num_draws=2)
    assert null.shape == (6,)
    with pytest.raises(ValueError, match="needs preds"):
        random_map_null(metric, target, mode="shuffle")
    with pytest.raises(ValueError, match="mode must be"):
        random_map_null(metric, target, preds, mode="gaussian")
    with pytest.raises(ValueError, match="per-map values"):
        random_map_null(map_mutual_information, target, preds)  # reduction="mean" returns a scalar
