"""The BVU's per-frame local mapper g: a camera frame -> the egocentric top-down map m'_t (paper Sec. III-C).

Every mapper's ``forward(frames (B,3,S,S)) -> (value (B,N,N), confidence (B,N,N) or None)``: ``value`` is the raw
pre-merge map (each merge in :mod:`esm_lit.models.merge` applies its own nonlinearity), ``confidence`` a per-cell
logit, present only for mappers built with ``confidence=True`` (for the gated merge). ``encode(frames) -> (B, F)``
gives the flattened 2D-CNN features (``feature_dim`` = F) that the LSTM Direct baseline reuses.
Frames are float, [-1, 1] in the paper's preprocessing ([0, 1] in the authors'); maps are N x N egocentric
(geometry.py: agent at the centre, forward up).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ._blocks import build_from, check_frames, deconv_up, encoder_2d, halvings


def _split(out: torch.Tensor, confidence: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
    """(B, 1 or 2, N, N) decoder output -> (value (B,N,N), confidence (B,N,N) or None)."""
    return out[:, 0], (out[:, 1] if confidence else None)


class PaperMapper(nn.Module):
    """2D-CNN encoder -> fully connected view-to-plan bottleneck -> deconvolutional decoder.

    The bottleneck is needed because the view -> top-down mapping is non-local (an image column maps to a ray of
    map cells). Encoder: 4x4 stride-2 convs from ``image_size`` down to 4x4, channels w, 2w, 4w, 4w...; bottleneck
    Linear(16*4w -> hidden) -> Linear(hidden -> 16*4w); decoder: 4x4 stride-2 transposed convs 4x4 -> map_size,
    channels halving, last layer linear (no norm, no activation). About 1.6 M parameters at the defaults.
    """

    def __init__(self, image_size: int = 64, map_size: int = 32, width: int = 32, hidden: int = 256,
                 confidence: bool = False, norm: str = "batch"):
        super().__init__()
        self.image_size, self.map_size, self.confidence = image_size, map_size, confidence
        self.encoder, c = encoder_2d(image_size, width, norm)
        self.feature_dim = c * 16
        self.to_plan = nn.Sequential(nn.Flatten(), nn.Linear(self.feature_dim, hidden), nn.ReLU(inplace=True),
                                     nn.Linear(hidden, self.feature_dim), nn.ReLU(inplace=True))
        n_up = halvings(map_size, 4, "map_size")
        layers, cin = [], c
        for _ in range(n_up - 1):
            cout = max(cin // 2, 8)
            layers.append(deconv_up(cin, cout, norm))
            cin = cout
        layers.append(nn.ConvTranspose2d(cin, 2 if confidence else 1, 4, 2, 1))
        self.decoder = nn.Sequential(*layers)
        self._c = c

    def encode(self, frames: torch.Tensor) -> torch.Tensor:
        """(B,3,S,S) -> flattened encoder features (B, feature_dim)."""
        check_frames(frames, self.image_size, type(self).__name__)
        return self.encoder(frames).flatten(1)

    def forward(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        z = self.to_plan(self.encode(frames)).view(-1, self._c, 4, 4)
        return _split(self.decoder(z), self.confidence)


class AuthorsMapper(nn.Module):
    """The authors' UCB_m18 encoder-decoder (authors_code.md Sec. 1.1), 22,036,483 parameters.

    Conv 4x4/2 3-128 (ReLU, no BN), 128-256, 256-512, 512-1024 (BN eps 1e-3 + ReLU); transposed conv 4x4/2
    1024-512-256-128 (BN + ReLU) and 128-1 with BN(1) + ReLU. Fully convolutional: the output has the input's size,
    so for ``image_size != map_size`` it is resized to ``map_size`` (bilinear, antialiased when shrinking; the
    authors resize the frame to 32x32 instead). With ``confidence=True`` the last layer has 2 channels: BN(2), ReLU
    on the value channel only, the confidence logit left raw.
    """

    def __init__(self, image_size: int = 32, map_size: int = 32, confidence: bool = False):
        super().__init__()
        halvings(image_size, 16, "image_size")
        self.image_size, self.map_size, self.confidence = image_size, map_size, confidence
        bn = lambda c: nn.BatchNorm2d(c, eps=1e-3)  # noqa: E731
        self.encoder = nn.Sequential(
            nn.Conv2d(3, 128, 4, 2, 1), nn.ReLU(inplace=True),
            nn.Conv2d(128, 256, 4, 2, 1), bn(256), nn.ReLU(inplace=True),
            nn.Conv2d(256, 512, 4, 2, 1), bn(512), nn.ReLU(inplace=True),
            nn.Conv2d(512, 1024, 4, 2, 1), bn(1024), nn.ReLU(inplace=True))
        out = 2 if confidence else 1
        self.decoder = nn.Sequential(
            nn.ConvTranspose2d(1024, 512, 4, 2, 1), bn(512), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(512, 256, 4, 2, 1), bn(256), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(256, 128, 4, 2, 1), bn(128), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(128, out, 4, 2, 1), bn(out))
        self.feature_dim = 1024 * (image_size // 16) ** 2

    def encode(self, frames: torch.Tensor) -> torch.Tensor:
        """(B,3,S,S) -> flattened encoder features (B, 1024 * (S/16)^2)."""
        check_frames(frames, self.image_size, type(self).__name__)
        return self.encoder(frames).flatten(1)

    def forward(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        check_frames(frames, self.image_size, type(self).__name__)
        out = self.decoder(self.encoder(frames))
        if self.image_size != self.map_size:
            out = F.interpolate(out, size=(self.map_size, self.map_size), mode="bilinear", align_corners=False,
                                antialias=self.map_size < self.image_size)
        value, conf = _split(out, self.confidence)
        return torch.relu(value), conf


#: name -> (class, default keyword arguments). "small" is the CPU default: the paper design at half width.
MAPPERS: dict[str, tuple[type[nn.Module], dict]] = {
    "paper": (PaperMapper, {}),
    "authors": (AuthorsMapper, {}),
    "small": (PaperMapper, {"width": 16, "hidden": 128}),
}


def build_mapper(name: str, **kw) -> nn.Module:
    """Build a mapper by name ("paper", "authors", "small"); ``kw`` override the constructor defaults."""
    return build_from(MAPPERS, name, "mapper", kw)


__all__ = ["PaperMapper", "AuthorsMapper", "MAPPERS", "build_mapper"]
