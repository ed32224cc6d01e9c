"""Local mappers and local baselines: shapes, parameter counts, registry errors."""
from __future__ import annotations

import pytest
import torch

from esm_lit.models import (AuthorsMapper, BiClassiMapper, BVU, ChanceMapper, PaperMapper, biclassi_merge,
                            build_mapper)
from esm_lit.models._blocks import n_params


@pytest.mark.parametrize("image_size", [32, 64, 128])
@pytest.mark.parametrize("confidence", [False, True])
def test_paper_mapper_shapes(image_size, confidence):
    m = PaperMapper(image_size=image_size, width=8, hidden=32, confidence=confidence)
    value, conf = m(torch.rand(2, 3, image_size, image_size) * 2 - 1)
    assert value.shape == (2, 32, 32) and value.dtype == torch.float32
    assert (conf is not None) == confidence and (conf is None or conf.shape == (2, 32, 32))
    assert m.encode(torch.zeros(2, 3, image_size, image_size)).shape == (2, m.feature_dim)


def test_param_counts_in_the_stated_ranges():
    assert n_params(AuthorsMapper()) == 22_036_483  # authors_code.md 1.1, BN gamma/beta included
    assert 0.3e6 <= n_params(build_mapper("paper")) <= 2e6
    assert 0.3e6 <= n_params(build_mapper("small")) < n_params(build_mapper("paper"))


def test_authors_mapper_nonneg_and_resized_output():
    m = AuthorsMapper(image_size=64, map_size=32, confidence=True)
    value, conf = m(torch.rand(3, 3, 64, 64))
    assert value.shape == conf.shape == (3, 32, 32)
    assert value.min() >= 0 and conf.min() < 0  # ReLU on the value only


def test_bad_sizes_and_names_raise():
    with pytest.raises(ValueError, match="image_size=48"):
        PaperMapper(image_size=48)
    with pytest.raises(ValueError, match=r"\['authors', 'paper', 'small'\]"):
        build_mapper("resnet")
    with pytest.raises(ValueError, match=r"\(B, 3, 64, 64\)"):
        PaperMapper()(torch.zeros(1, 3, 32, 32))


def test_biclassi_integrates_thresholded_classifications():
    mapper = BiClassiMapper(width=8, hidden=32).eval()
    bvu = BVU(mapper, biclassi_merge())
    frames = torch.rand(2, 3, 3, 64, 64)
    beliefs, _ = bvu(frames, torch.zeros(2, 3, 3))
    logits = torch.stack([mapper(frames[:, t])[0] for t in range(3)], 1)
    union = (torch.sigmoid(logits) > 0.5).float().cummax(dim=1).values  # running union with zero motion
    torch.testing.assert_close(beliefs, union)


def test_chance_mapper_is_uniform_and_seeded():
    a, b = ChanceMapper(seed=3), ChanceMapper(seed=3)
    x = a(torch.zeros(64, 3, 8, 8))[0]
    torch.testing.assert_close(x, b(torch.zeros(64, 3, 8, 8))[0])
    assert x.shape == (64, 32, 32) and 0 <= x.min() and x.max() <= 1
    assert abs(x.mean().item() - 0.5) < 0.01 and abs(x.var().item() - 1 / 12) < 0.005
    a.reset()
    torch.testing.assert_close(a.sample(64), x)
