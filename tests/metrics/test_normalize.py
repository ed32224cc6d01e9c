"""mat2gray semantics (constant maps included), MATLAB rounding, the 256-level quantisation."""
from __future__ import annotations

import decimal

import numpy as np
import pytest
import torch
from sklearn.preprocessing import minmax_scale

from esm_lit.metrics import mat2gray, round_half_away
from esm_lit.metrics._normalize import equal_width_bins, quantize_levels


def test_mat2gray_matches_minmax_scaling_per_map():
    x = torch.randn(4, 5, 6, dtype=torch.float64) * 3 + 2
    got = mat2gray(x)
    for i in range(4):
        want = minmax_scale(x[i].numpy().reshape(-1)).reshape(5, 6)
        np.testing.assert_allclose(got[i].numpy(), want, rtol=0, atol=1e-15)


@pytest.mark.parametrize("value, expected", [(0.0, 0.0), (0.3, 0.3), (1.0, 1.0), (7.0, 1.0), (-2.0, 0.0)])
def test_mat2gray_of_a_constant_map_is_the_input_clipped_to_unit_interval(value, expected):
    out = mat2gray(torch.full((1, 3, 3), value, dtype=torch.float64))
    assert torch.equal(out, torch.full((1, 3, 3), expected, dtype=torch.float64))


def test_mat2gray_with_mask_uses_only_valid_cells():
    x = torch.tensor([[[0.0, 2.0], [4.0, 100.0]]])
    mask = torch.tensor([[[True, True], [True, False]]])
    assert mat2gray(x, mask).tolist() == [[[0.0, 0.5], [1.0, 0.0]]]


def test_round_half_away_from_zero_unlike_torch_round():
    x = torch.tensor([0.5, 1.5, 2.5, 254.5, -0.5, -2.5, 2.4999999999999996, 0.49999999999999994], dtype=torch.float64)
    want = [float(decimal.Decimal(v).quantize(decimal.Decimal(1), rounding=decimal.ROUND_HALF_UP)) for v in x.tolist()]
    assert round_half_away(x).tolist() == want
    assert torch.round(x)[:3].tolist() == [0.0, 2.0, 2.0]  # half to even: the trap the authors' code does not fall in


def test_quantize_levels_rounds_exact_halves_up():
    k = torch.arange(255, dtype=torch.float64)
    x = (2 * k + 1) / 510  # 255 * x == k + 0.5 exactly in float64
    assert torch.equal(255 * x, k + 0.5)
    assert torch.equal(quantize_levels(x), (k + 1).long())
    assert quantize_levels(torch.tensor([0.0, 1.0], dtype=torch.float64)).tolist() == [0, 255]


def test_equal_width_bins_two_bins_is_threshold_at_half():
    x = torch.tensor([0.0, 0.4999, 0.5, 0.99, 1.0], dtype=torch.float64)
    assert equal_width_bins(x, 2).tolist() == [0, 0, 1, 1, 1]
    assert equal_width_bins(x, 4).tolist() == [0, 1, 2, 3, 3]
