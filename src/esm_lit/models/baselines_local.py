"""Local-map baselines of paper Fig. 5: BiClassi (per-cell free/not-free classifier) and Chance.

Both follow the mapper interface ``forward(frames) -> (value (B,N,N), None)`` so they drop into ``BVU``.
BiClassi is integrated over time with ``biclassi_merge()`` = ClampMerge(value_activation="threshold"):
m_t = max(S(m_{t-1}), 1[sigmoid(logit_t) > 0.5]), the union of the thresholded per-frame classifications
(the authors' result files for it are named ``*_thres``).
"""
from __future__ import annotations

import torch
from torch import nn

from .bvu_mapper import PaperMapper
from .merge import ClampMerge


class BiClassiMapper(nn.Module):
    """2D-CNN that classifies every map cell free (1) or not (0): ``forward -> (logits (B,N,N), None)``.

    Same encoder / bottleneck / decoder as PaperMapper (so the comparison isolates the loss: BCE on logits vs
    L2 on a belief); train with ``BCEWithLogitsLoss`` against the binarised current-frame GT.
    """

    def __init__(self, image_size: int = 64, map_size: int = 32, width: int = 32, hidden: int = 256,
                 norm: str = "batch"):
        super().__init__()
        self.net = PaperMapper(image_size=image_size, map_size=map_size, width=width, hidden=hidden, norm=norm)
        self.image_size, self.map_size, self.confidence = image_size, map_size, False
        self.feature_dim = self.net.feature_dim

    def encode(self, frames: torch.Tensor) -> torch.Tensor:
        return self.net.encode(frames)

    def forward(self, frames: torch.Tensor) -> tuple[torch.Tensor, None]:
        return self.net(frames)[0], None


def biclassi_merge(threshold: float = 0.5) -> ClampMerge:
    """The merge that integrates BiClassi logits: union of cells with sigmoid(logit) > threshold."""
    return ClampMerge(value_activation="threshold", threshold=threshold)


class ChanceMapper(nn.Module):
    """Chance baseline: an independent U(0, 1) belief per cell from a seeded generator (no parameters).

    ``forward(frames) -> (u (B,N,N), None)``; with ClampMerge ``predict_single`` returns u itself. ``sample(B)``
    draws maps directly; ``reset(seed)`` restarts the stream (same seed -> same maps).
    """

    def __init__(self, map_size: int = 32, seed: int = 0):
        super().__init__()
        self.map_size, self.confidence, self.seed = map_size, False, int(seed)
        self.generator = torch.Generator(device="cpu")
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self.seed = self.seed if seed is None else int(seed)
        self.generator.manual_seed(self.seed)

    def sample(self, batch: int, device=None, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        n = self.map_size
        return torch.rand(batch, n, n, generator=self.generator, dtype=dtype).to(device)

    def forward(self, frames: torch.Tensor) -> tuple[torch.Tensor, None]:
        return self.sample(frames.shape[0], device=frames.device, dtype=frames.dtype), None


__all__ = ["BiClassiMapper", "biclassi_merge", "ChanceMapper"]
