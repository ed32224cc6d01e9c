"""The Place Unit: an embedding h(I_t) of a camera frame for place recognition (paper Sec. III-D, eq. 3).

Place nets map frames (B,3,S,S) to embeddings (B,D). ``triplet_loss`` is the paper's softmax-ratio loss,
``embedding_distance`` the (N, M) distance matrix used for loop-closure scoring.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ._blocks import build_from, check_frames, encoder_2d, halvings

DISTANCES = ("mse", "l1")


class PaperPlaceNet(nn.Module):
    """2D-CNN (4x4 stride-2 convs down to 4x4, channels w, 2w, 4w, 4w...) -> Linear(hidden) -> Linear(dim).

    The paper specifies only "a 2D-CNN" and D = 128; ``nonneg=True`` adds the authors' final ReLU.
    ``norm_scale``: embeddings scaled to the L2 norm ``norm_scale * sqrt(dim)`` (so the mse distance lies in
    [0, 4 norm_scale^2]); None (default): unnormalised, as the paper.
    """

    def __init__(self, image_size: int = 64, dim: int = 128, width: int = 32, hidden: int = 256,
                 nonneg: bool = False, norm: str = "batch", norm_scale: float | None = None):
        super().__init__()
        if norm_scale is not None and not norm_scale > 0:
            raise ValueError(f"norm_scale must be > 0 or None, got {norm_scale}")
        self.image_size, self.dim, self.norm_scale = image_size, dim, norm_scale
        self.features, c = encoder_2d(image_size, width, norm)
        head = [nn.Flatten(), nn.Linear(c * 16, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, dim)]
        self.head = nn.Sequential(*head, *([nn.ReLU()] if nonneg else []))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        check_frames(frames, self.image_size, type(self).__name__)
        h = self.head(self.features(frames))
        if self.norm_scale is None:
            return h
        return F.normalize(h, dim=-1) * (self.norm_scale * self.dim ** 0.5)


class AuthorsPlaceNet(nn.Module):
    """The authors' Triplet_m7 branch (authors_code.md Sec. 1.3): VGG-like, BN eps 1e-3, 128-D non-negative output.

    5,862,656 parameters at 128 x 128 input. Other sizes (multiples of 64) change only the first Linear's input
    (512 * (S/64)^2).
    """

    def __init__(self, image_size: int = 128, dim: int = 128):
        super().__init__()
        halvings(image_size, 64, "image_size")
        self.image_size, self.dim = image_size, dim

        def cbr(cin, cout, k, s):
            return [nn.Conv2d(cin, cout, k, s, 1), nn.BatchNorm2d(cout, eps=1e-3), nn.ReLU(inplace=True)]

        self.features = nn.Sequential(
            *cbr(3, 64, 4, 2),
            *cbr(64, 64, 3, 1), nn.MaxPool2d(2),
            *cbr(64, 128, 4, 2),
            *cbr(128, 128, 3, 1), nn.MaxPool2d(2),
            *cbr(128, 256, 3, 1), *cbr(256, 256, 3, 1), nn.MaxPool2d(2),
            *cbr(256, 512, 3, 1), *cbr(512, 512, 3, 1), nn.MaxPool2d(2))
        flat = 512 * (image_size // 64) ** 2
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(flat, 512), nn.ReLU(inplace=True), nn.Linear(512, dim),
                                  nn.ReLU())

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        check_frames(frames, self.image_size, type(self).__name__)
        return self.head(self.features(frames))


PLACE_NETS: dict[str, tuple[type[nn.Module], dict]] = {
    "paper": (PaperPlaceNet, {}),
    "authors": (AuthorsPlaceNet, {}),
    "small": (PaperPlaceNet, {"width": 16, "hidden": 128}),
}


def build_place_net(name: str, **kw) -> nn.Module:
    """Build a place net by name ("paper", "authors", "small"); ``kw`` override the constructor defaults."""
    return build_from(PLACE_NETS, name, "place net", kw)


def _check_distance(distance: str) -> None:
    if distance not in DISTANCES:
        raise ValueError(f"distance={distance!r}: choose one of {list(DISTANCES)}")


def pair_distance(a: torch.Tensor, b: torch.Tensor, distance: str = "mse") -> torch.Tensor:
    """Row-wise distance of (B,D) embeddings -> (B,): "mse" = mean_d (a-b)^2 (paper), "l1" = sum_d |a-b| (authors)."""
    _check_distance(distance)
    diff = a - b
    return diff.pow(2).mean(-1) if distance == "mse" else diff.abs().sum(-1)


def embedding_distance(a: torch.Tensor, b: torch.Tensor, distance: str = "mse") -> torch.Tensor:
    """All-pairs distance (N,D) x (M,D) -> (N,M), same definitions as ``pair_distance``."""
    _check_distance(distance)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"embeddings must be (N,D) and (M,D); got {tuple(a.shape)} and {tuple(b.shape)}")
    if distance == "l1":
        return torch.cdist(a, b, p=1.0)
    d2 = torch.cdist(a, b, p=2.0, compute_mode="donot_use_mm_for_euclid_dist").pow(2)
    return d2 / a.shape[1]


def triplet_loss(anchor: torch.Tensor, positive: torch.Tensor, negative: torch.Tensor,
                 distance: str = "mse") -> torch.Tensor:
    """Paper eq. 3 (softmax ratio, no margin): mean_b -log(e^{-D+} / (e^{-D+} + e^{-D-})) = mean softplus(D+ - D-).

    anchor, positive, negative: (B,D). Returns a scalar.
    """
    if not (anchor.shape == positive.shape == negative.shape) or anchor.ndim != 2:
        raise ValueError(f"triplet embeddings must all be (B,D); got {tuple(anchor.shape)}, "
                         f"{tuple(positive.shape)}, {tuple(negative.shape)}")
    d_pos = pair_distance(anchor, positive, distance)
    d_neg = pair_distance(anchor, negative, distance)
    return F.softplus(d_pos - d_neg).mean()


__all__ = ["PaperPlaceNet", "AuthorsPlaceNet", "PLACE_NETS", "build_place_net", "pair_distance",
           "embedding_distance", "triplet_loss", "DISTANCES"]
