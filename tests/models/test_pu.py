"""Place nets and the triplet loss against hand computations and scipy."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.distance import cdist

from esm_lit.models import AuthorsPlaceNet, PaperPlaceNet, build_place_net, embedding_distance, triplet_loss
from esm_lit.models._blocks import n_params


def test_authors_place_net_count_and_nonneg():
    net = AuthorsPlaceNet()
    assert n_params(net) == 5_862_656  # authors_code.md 1.3, per branch
    e = net(torch.rand(2, 3, 128, 128))
    assert e.shape == (2, 128) and e.min() >= 0


@pytest.mark.parametrize("size", [32, 64, 128])
def test_paper_place_net_shapes(size):
    net = build_place_net("small", image_size=size, dim=16)
    assert net(torch.rand(2, 3, size, size)).shape == (2, 16)
    assert isinstance(build_place_net("paper"), PaperPlaceNet)
    with pytest.raises(ValueError, match="choose one of"):
        build_place_net("vgg")


def test_triplet_loss_by_hand():
    a = torch.tensor([[0.0, 1.0], [2.0, 0.0]])
    p = torch.tensor([[0.0, 2.0], [2.0, 1.0]])
    n = torch.tensor([[1.0, 1.0], [0.0, 0.0]])
    # mse: D+ = (0 + 1)/2, (0 + 1)/2 ; D- = (1 + 0)/2, (4 + 0)/2
    pairs = [(0.5, 0.5), (0.5, 2.0)]
    expect = np.mean([-math.log(math.exp(-dp) / (math.exp(-dp) + math.exp(-dn))) for dp, dn in pairs])
    assert triplet_loss(a, p, n).item() == pytest.approx(expect, rel=1e-6)
    # l1: D+ = 1, 1 ; D- = 1, 2
    expect = np.mean([-math.log(math.exp(-dp) / (math.exp(-dp) + math.exp(-dn))) for dp, dn in [(1, 1), (1, 2)]])
    assert triplet_loss(a, p, n, distance="l1").item() == pytest.approx(expect, rel=1e-6)
    with pytest.raises(ValueError, match="distance"):
        triplet_loss(a, p, n, distance="cos")


def test_embedding_distance_matches_scipy():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(7, 16)), rng.normal(size=(5, 16))
    ta, tb = torch.as_tensor(a), torch.as_tensor(b)
    np.testing.assert_allclose(embedding_distance(ta, tb, "mse").numpy(), cdist(a, b, "sqeuclidean") / 16, rtol=1e-9)
    np.testing.assert_allclose(embedding_distance(ta, tb, "l1").numpy(), cdist(a, b, "cityblock"), rtol=1e-9)


def test_norm_scale_fixes_the_embedding_norm():
    torch.manual_seed(0)
    x = torch.rand(4, 3, 32, 32) * 2 - 1
    free = build_place_net("small", image_size=32, dim=16).eval()
    scaled = build_place_net("small", image_size=32, dim=16, norm_scale=2.0).eval()
    scaled.load_state_dict(free.state_dict())  # no extra parameters: the same weights load both ways
    h, hs = free(x), scaled(x)
    torch.testing.assert_close(hs.norm(dim=1), torch.full((4,), 2.0 * 16 ** 0.5))
    torch.testing.assert_close(hs, h / h.norm(dim=1, keepdim=True) * 8.0)
    with pytest.raises(ValueError, match="norm_scale"):
        build_place_net("small", image_size=32, norm_scale=0.0)
