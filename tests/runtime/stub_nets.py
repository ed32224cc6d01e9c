"""Stand-in networks for step-loop tests: the frame *is* the map, so the test decides what the BVU sees."""
from __future__ import annotations

from torch import nn


class FrameIsTheMap(nn.Module):
    """(B,3,32,32) frames -> value logits 20 * ch0, confidence logits 20 * ch1."""

    map_size = 32

    def forward(self, frames):
        return 20.0 * frames[:, 0], 20.0 * frames[:, 1]


class FrameCode(nn.Module):
    """Place embedding = the first 8 pixels of channel 2 (a test sets a code per place)."""

    def forward(self, frames):
        return frames[:, 2].flatten(1)[:, :8]
