"""ESMNStream's fused nets (models/fused.py) give the plain modules' maps, embeddings and matches, and follow
weight changes at reset()."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from esm_lit.streaming import ESMNStream
from esm_lit.runtime.parts import build_parts

SETTINGS = dict(memory="world", memory_size=96, pu_dim=32, pu_kwargs={"width": 8, "hidden": 32}, recent_window=6,
                radius_m=3.0, alpha=0.0)


def _parts(seed: int = 0, **settings):
    torch.manual_seed(seed)
    parts = build_parts({**SETTINGS, **settings})
    g = torch.Generator().manual_seed(seed)
    for net in (parts["bvu"], parts["place_net"]):
        for m in net.modules():
            if isinstance(m, nn.BatchNorm2d):  # non-trivial statistics, so the folding is exercised
                m.running_mean.copy_(torch.rand(m.num_features, generator=g) - 0.5)
                m.running_var.copy_(torch.rand(m.num_features, generator=g) + 0.5)
    return parts


def _episode(T: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    frames = rng.integers(0, 255, size=(T, 64, 64, 3), dtype=np.uint8)
    moves = np.stack([rng.uniform(0, 0.1, T), rng.uniform(-0.02, 0.02, T), rng.uniform(-0.17, 0.17, T)], 1)
    moves[0] = 0
    return frames, moves


@pytest.mark.parametrize("memory", ["world", "egocentric"])
def test_fused_stream_equals_the_plain_modules(memory):
    settings = {**SETTINGS, "memory": memory}
    fast = ESMNStream(_parts(**settings), settings)
    plain = ESMNStream(_parts(**settings), settings, fuse=False)
    assert fast.core.frontend is not None and plain.core.frontend is None
    frames, moves = _episode(30)
    for s in (fast, plain):
        s.reset((1.0, 2.0, 0.3))
    for t in range(len(frames)):
        a, b = fast.step(frames[t], moves[t]), plain.step(frames[t], moves[t])
        assert (a["local"] - b["local"]).abs().max() < 1e-5
        assert (a["global"] - b["global"]).abs().max() < 1e-5
        ma, mb = a["loop_closure"], b["loop_closure"]
        assert (ma is None) == (mb is None)
        if ma is not None:
            assert (ma.step, ma.match) == (mb.step, mb.match) and abs(ma.score - mb.score) < 1e-5
        np.testing.assert_array_equal(a["pose"], b["pose"])
    assert fast.core.matches  # alpha=0 with a wide gate: the search ran on every step after the recent window
    emb = fast.core.detector.descriptors - plain.core.detector.descriptors
    assert emb.abs().max() < 1e-5


def test_fused_nets_are_rebuilt_at_reset_when_the_weights_change():
    stream = ESMNStream(_parts(0), SETTINGS)
    frames, moves = _episode(1)
    first = stream.core.frontend
    stream.reset()
    assert stream.core.frontend is first  # unchanged weights: kept
    new = _parts(5)
    stream.parts["place_net"].load_state_dict(new["place_net"].state_dict())
    stream.parts["bvu"].load_state_dict(new["bvu"].state_dict())
    stream.reset()
    assert stream.core.frontend is not first
    out = stream.step(frames[0], moves[0])
    plain = ESMNStream(new, SETTINGS, fuse=False)
    ref = plain.step(frames[0], moves[0])
    assert (out["local"] - ref["local"]).abs().max() < 1e-5
