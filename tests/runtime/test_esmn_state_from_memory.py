"""The BVU reads m_{t-1} from the GU memory (paper Sec. III-E): a revisited place starts from what was mapped there.

The mapper is a frame-coded stand-in (the frame *is* the map: channel 0 = free-space logit sign, channel 1 =
confidence sign), so the belief the core should return after a round trip is known exactly.
"""
from __future__ import annotations

import pytest
import torch
from torch import nn

from esm_lit.models import BVU
from esm_lit.models.merge import GatedMerge
from esm_lit.runtime.core import ESMNCore
from esm_lit.runtime.parts import build_memory


class FrameIsTheMap(nn.Module):
    """(B,3,32,32) frames -> value logits 20 * ch0, confidence logits 20 * ch1 (each (B,32,32))."""

    map_size = 32

    def forward(self, frames):
        return 20.0 * frames[:, 0], 20.0 * frames[:, 1]


def _core(kind: str, from_memory: bool) -> ESMNCore:
    bvu = BVU(FrameIsTheMap(), GatedMerge(), map_extent=7.68, map_size=32)
    mem = build_memory(kind, 140, 0.24, 0, False, map_channels=2 if from_memory else 1)  # 33.6 m: keeps all
    return ESMNCore(bvu, None, mem, None, state_from_memory=from_memory)


@pytest.mark.parametrize("kind", ["world", "egocentric"])
def test_a_revisit_recovers_the_map_only_when_the_bvu_reads_the_memory(kind):
    pattern = (torch.rand(32, 32, generator=torch.Generator().manual_seed(0)) > 0.5).float()
    seen = torch.stack([2 * pattern - 1, torch.ones(32, 32), torch.zeros(32, 32)])[None]  # confident view
    blind = torch.stack([-torch.ones(32, 32), -torch.ones(32, 32), torch.zeros(32, 32)])[None]  # no confidence
    away, back = torch.tensor([[0.96, 0.0, 0.0]]), torch.tensor([[-0.96, 0.0, 0.0]])  # 4 cells a step
    out = {}
    for from_memory in (True, False):
        core = _core(kind, from_memory)
        core.step(seen, torch.zeros(1, 3))
        for _ in range(11):  # 10.6 m forward: the mapped area leaves the 7.68 m local window completely
            core.step(blind, away)
        for _ in range(11):
            last = core.step(blind, back)["local"][0]
        out[from_memory] = last
    torch.testing.assert_close(out[True], pattern, atol=1e-3, rtol=0)  # whole-cell moves: recovered exactly
    assert out[False].abs().max() < 1e-3  # the BVU alone forgot it: its own state only spans the local window


def test_state_from_memory_checks_the_memory_and_the_state_resolution():
    bvu = BVU(FrameIsTheMap(), GatedMerge(), map_extent=7.68, map_size=32)
    with pytest.raises(ValueError, match="map channels"):
        ESMNCore(bvu, None, build_memory("world", 100, 0.24, 0, False, map_channels=1), None)
    up = BVU(FrameIsTheMap(), GatedMerge(), map_extent=7.68, map_size=32, state_upsample=2)
    with pytest.raises(ValueError, match="state_upsample"):
        ESMNCore(up, None, build_memory("world", 100, 0.24, 0, False, map_channels=2), None)
