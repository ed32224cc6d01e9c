"""The fused inference copy of the mapper and the place net computes what the modules compute (random weights,
random BatchNorm statistics), never touches the modules, and says which nets it covers."""
from __future__ import annotations

import copy

import pytest
import torch
from torch import nn

from esm_lit.models.bvu_mapper import build_mapper
from esm_lit.models.fused import FusedFrontEnd
from esm_lit.models.pu import build_place_net


def _randomise(*nets: nn.Module, seed: int = 0) -> None:
    """Random weights and BatchNorm statistics (a fresh net has mean 0, var 1, gamma 1: folding would be trivial)."""
    g = torch.Generator().manual_seed(seed)
    for net in nets:
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.running_mean.copy_(torch.rand(m.num_features, generator=g) * 2 - 1)
                m.running_var.copy_(torch.rand(m.num_features, generator=g) * 1.5 + 0.5)
                m.weight.data.copy_(torch.rand(m.num_features, generator=g) + 0.5)
                m.bias.data.copy_(torch.rand(m.num_features, generator=g) - 0.5)
            elif isinstance(m, (nn.Conv2d, nn.ConvTranspose2d, nn.Linear)) and m.bias is not None:
                m.bias.data.copy_(torch.rand(m.bias.shape, generator=g) * 0.2 - 0.1)
        net.eval()


def _frames(n: int, size: int, seed: int = 1) -> torch.Tensor:
    return torch.rand(n, 1, 3, size, size, generator=torch.Generator().manual_seed(seed)) * 2 - 1


@pytest.mark.parametrize("mapper_kw, pu_kw, shared", [
    (dict(name="small"), dict(name="small", dim=128), True),                         # the benchmark's pair
    (dict(name="small", confidence=True), dict(name="small", dim=32, nonneg=True), True),  # 2-channel output
    (dict(name="small", width=8, hidden=32), dict(name="small", dim=16, norm_scale=1.0), False),  # own encoders
    (dict(name="small", norm="none"), dict(name="small", norm="none"), True),        # conv biases, no BatchNorm
    (dict(name="paper", image_size=32), dict(name="paper", image_size=32, dim=64), True),
])
def test_fused_equals_the_modules(mapper_kw, pu_kw, shared):
    torch.manual_seed(0)
    size = mapper_kw.get("image_size", 64)
    mapper = build_mapper(mapper_kw.pop("name"), **{"image_size": size, **mapper_kw})
    place = build_place_net(pu_kw.pop("name"), **{"image_size": size, **pu_kw})
    _randomise(mapper, place)
    before = copy.deepcopy((mapper.state_dict(), place.state_dict()))
    fused = FusedFrontEnd(mapper, place)
    assert fused.shared == shared
    with torch.inference_mode():
        for x in _frames(4, size):
            value, conf = mapper(x)
            emb = place(x)
            v2, c2, e2 = fused(x)
            assert (v2 - value).abs().max() < 1e-5 and (e2 - emb).abs().max() < 1e-5
            assert (c2 is None) == (conf is None)
            if conf is not None:
                assert (c2 - conf).abs().max() < 1e-5
    for a, b in zip(before, (mapper.state_dict(), place.state_dict())):  # the modules are not touched
        assert all(torch.equal(a[k], b[k]) for k in a)


def test_one_net_alone_and_unsupported_nets():
    torch.manual_seed(1)
    mapper, place = build_mapper("small"), build_place_net("small")
    _randomise(mapper, place, seed=3)
    x = _frames(1, 64)[0]
    with torch.inference_mode():
        v, c, e = FusedFrontEnd(mapper, None)(x)
        assert e is None and c is None and (v - mapper(x)[0]).abs().max() < 1e-5
        v, c, e = FusedFrontEnd(None, place)(x)
        assert v is None and (e - place(x)).abs().max() < 1e-5
    group = build_mapper("small", norm="group").eval()
    assert not FusedFrontEnd.supports_mapper(group)
    assert not FusedFrontEnd.supports_mapper(build_mapper("authors").eval())
    assert not FusedFrontEnd.supports_mapper(build_mapper("small").train())  # batch statistics: nothing to fold
    assert FusedFrontEnd(group, place).mapper is None  # the mapper then runs as a module
    with pytest.raises(ValueError, match="neither net"):
        FusedFrontEnd(group, None)
    with pytest.raises(ValueError, match="frames must be"):
        FusedFrontEnd(mapper, place)(torch.zeros(2, 3, 64, 64))


def test_version_changes_when_weights_load_or_train_mode():
    mapper, place = build_mapper("small").eval(), build_place_net("small").eval()
    v0 = FusedFrontEnd.version(mapper, place)
    assert FusedFrontEnd.version(mapper, place) == v0
    place.load_state_dict(build_place_net("small").state_dict())
    v1 = FusedFrontEnd.version(mapper, place)
    assert v1 != v0
    mapper.train()
    assert FusedFrontEnd.version(mapper, place) != v1
