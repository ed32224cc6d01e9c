"""The Grid Unit map corrector (paper Sec. IV-C): a 3D-CNN over a time stack of global maps.

Inputs: the local map predicted at the anchor (B,N,N), the local map predicted at the recalled place (B,N,N) and
the past integrated global maps (B,S,G,G) (oldest first). Output: the corrected global map (B,G,G) = the latest
global map + a learned residual (the last layer starts at zero, so an untrained corrector returns the latest map).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class MapCorrector(nn.Module):
    """Locals resized to G (bilinear) and stacked after the S global maps as 2 more slices: a (B,1,S+2,G,G)
    volume -> ``depth`` Conv3d 3x3x3 layers (spatial dilation 1, 2, 4, ... to widen the receptive field, ReLU)
    -> mean over the time axis -> 1x1 conv -> residual. Any S >= 1 works at run time."""

    def __init__(self, width: int = 16, depth: int = 3):
        super().__init__()
        if depth < 1 or width < 1:
            raise ValueError(f"width={width} and depth={depth} must be >= 1")
        layers, cin = [], 1
        for i in range(depth):
            d = 2 ** i
            layers += [nn.Conv3d(cin, width, 3, padding=(1, d, d), dilation=(1, d, d)), nn.ReLU(inplace=True)]
            cin = width
        self.body = nn.Sequential(*layers)
        self.head = nn.Conv2d(width, 1, 1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def forward(self, anchor_local: torch.Tensor, recalled_local: torch.Tensor,
                past_globals: torch.Tensor) -> torch.Tensor:
        if past_globals.ndim != 4 or past_globals.shape[-1] != past_globals.shape[-2]:
            raise ValueError(f"past_globals must be (B,S,G,G); got {tuple(past_globals.shape)}")
        B, S, G, _ = past_globals.shape
        for name, x in (("anchor_local", anchor_local), ("recalled_local", recalled_local)):
            if x.ndim != 3 or x.shape[0] != B or x.shape[-1] != x.shape[-2]:
                raise ValueError(f"{name} must be (B={B},N,N); got {tuple(x.shape)}")
        locs = torch.stack([anchor_local, recalled_local], 1).to(past_globals.dtype)
        if locs.shape[-1] != G:
            locs = F.interpolate(locs, size=(G, G), mode="bilinear", align_corners=False,
                                 antialias=locs.shape[-1] > G)
        vol = torch.cat([past_globals, locs], 1).unsqueeze(1)  # (B,1,S+2,G,G)
        feat = self.body(vol).mean(dim=2)  # collapse time
        return past_globals[:, -1] + self.head(feat)[:, 0]


__all__ = ["MapCorrector"]
