"""Global-map baselines of paper Table I: LSTM Direct and a feed-forward 3D-CNN, both frames -> global map.

Both output free beliefs in [0, 1] (sigmoid) of shape (B, [T,] G, G) with G = ``out_size``.
"""
from __future__ import annotations

import torch
from torch import nn

from ._blocks import check_frames, halvings


class LSTMDirect(nn.Module):
    """The BVU's 2D-CNN encoder -> LSTM(hidden) -> fully connected -> global map, at every step (paper IV-C).

    encoder: a module with ``encode(frames) -> (B,F)`` and ``feature_dim`` (every mapper in bvu_mapper.py), or any
    module frames -> (B,F) with ``feature_dim`` passed explicitly.
    """

    def __init__(self, encoder: nn.Module, hidden: int = 256, out_size: int = 64, feature_dim: int | None = None):
        super().__init__()
        self.encoder, self.out_size = encoder, out_size
        fdim = feature_dim if feature_dim is not None else getattr(encoder, "feature_dim", None)
        if fdim is None:
            raise ValueError("LSTMDirect: the encoder has no feature_dim; pass feature_dim=")
        self.lstm = nn.LSTM(fdim, hidden, batch_first=True)
        self.fc = nn.Linear(hidden, out_size * out_size)

    def _encode(self, frames: torch.Tensor) -> torch.Tensor:
        enc = getattr(self.encoder, "encode", None)
        return (enc(frames) if enc is not None else self.encoder(frames)).flatten(1)

    def forward(self, frames: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor] | None = None):
        """frames (B,T,3,H,W) -> (maps (B,T,G,G) in [0,1], (h, c) LSTM state for the next chunk)."""
        if frames.ndim != 5:
            raise ValueError(f"frames must be (B,T,3,H,W); got {tuple(frames.shape)}")
        B, T = frames.shape[:2]
        feats = self._encode(frames.flatten(0, 1)).view(B, T, -1)
        out, state = self.lstm(feats, state)
        maps = torch.sigmoid(self.fc(out)).view(B, T, self.out_size, self.out_size)
        return maps, state


class CNN3DDirect(nn.Module):
    """Feed-forward 3D-CNN over ``n_frames`` frames (one every 15 steps in the paper) -> global map (B,G,G).

    Conv3d kernel (3,4,4), stride (1,2,2) from ``image_size`` down to 4x4 (channels w, 2w, 4w, 4w...), then
    Linear over the whole (C, n_frames, 4, 4) volume -> hidden -> G*G. The input length is fixed: longer episodes
    exceed the model's capacity (the paper's "t > model's capacity"); use ``every_kth`` to subsample.
    """

    def __init__(self, n_frames: int, out_size: int = 64, image_size: int = 64, width: int = 16,
                 hidden: int = 256):
        super().__init__()
        if n_frames < 1:
            raise ValueError(f"n_frames={n_frames} must be >= 1")
        self.n_frames, self.out_size, self.image_size = n_frames, out_size, image_size
        layers, cin = [], 3
        for i in range(halvings(image_size, 4, "image_size")):
            cout = width * min(2 ** i, 4)
            layers += [nn.Conv3d(cin, cout, (3, 4, 4), (1, 2, 2), (1, 1, 1)), nn.BatchNorm3d(cout),
                       nn.ReLU(inplace=True)]
            cin = cout
        self.features = nn.Sequential(*layers)
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(cin * n_frames * 16, hidden), nn.ReLU(inplace=True),
                                  nn.Linear(hidden, out_size * out_size))

    @staticmethod
    def every_kth(frames: torch.Tensor, k: int = 15) -> torch.Tensor:
        """(B,T,3,H,W) -> (B,ceil(T/k),3,H,W): frames 0, k, 2k, ..."""
        return frames[:, ::k]

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        if frames.ndim != 5 or frames.shape[1] != self.n_frames:
            raise ValueError(f"CNN3DDirect takes exactly n_frames={self.n_frames} frames (B,{self.n_frames},3,H,W); "
                             f"got {tuple(frames.shape)}")
        check_frames(frames[:, 0], self.image_size, type(self).__name__)
        z = self.features(frames.transpose(1, 2))  # (B,C,T,4,4)
        return torch.sigmoid(self.head(z)).view(-1, self.out_size, self.out_size)


__all__ = ["LSTMDirect", "CNN3DDirect"]
