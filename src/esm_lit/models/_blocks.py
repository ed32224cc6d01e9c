"""Small building blocks shared by the sub-networks: size checks, norm layers, conv stacks."""
from __future__ import annotations

import math

import torch
from torch import nn


def halvings(size: int, floor: int, what: str) -> int:
    """Number of stride-2 halvings from ``size`` down to ``floor``; ValueError naming ``what`` if not exact."""
    k = math.log2(size / floor) if size >= floor else -1.0
    if size < floor or k != int(k):
        raise ValueError(f"{what}={size} must be {floor} times a power of two (e.g. {floor * 8}, {floor * 16})")
    return int(k)


def norm2d(kind: str, channels: int) -> nn.Module:
    """'batch' (BatchNorm2d), 'group' (GroupNorm, 8 groups or fewer) or 'none'."""
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    if kind == "group":
        return nn.GroupNorm(math.gcd(8, channels), channels)
    if kind == "none":
        return nn.Identity()
    raise ValueError(f"norm={kind!r}: choose one of ['batch', 'group', 'none']")


def conv_down(cin: int, cout: int, norm: str) -> nn.Sequential:
    """4x4 stride-2 conv (halves H, W) + norm + ReLU."""
    return nn.Sequential(nn.Conv2d(cin, cout, 4, 2, 1, bias=norm == "none"), norm2d(norm, cout), nn.ReLU(inplace=True))


def deconv_up(cin: int, cout: int, norm: str) -> nn.Sequential:
    """4x4 stride-2 transposed conv (doubles H, W) + norm + ReLU."""
    return nn.Sequential(nn.ConvTranspose2d(cin, cout, 4, 2, 1, bias=norm == "none"), norm2d(norm, cout),
                         nn.ReLU(inplace=True))


def encoder_2d(image_size: int, width: int, norm: str, floor: int = 4, max_mult: int = 4) -> tuple[nn.Sequential, int]:
    """Stride-2 conv encoder (B,3,S,S) -> (B,C,floor,floor); channels width, 2w, 4w, 4w, ... Returns (net, C)."""
    n = halvings(image_size, floor, "image_size")
    layers, cin = [], 3
    for i in range(n):
        cout = width * min(2 ** i, max_mult)
        layers.append(conv_down(cin, cout, norm))
        cin = cout
    return nn.Sequential(*layers), cin


def check_frames(frames: torch.Tensor, image_size: int, who: str) -> None:
    """ValueError unless frames is (B, 3, image_size, image_size)."""
    if frames.ndim != 4 or frames.shape[1] != 3 or frames.shape[-2:] != (image_size, image_size):
        raise ValueError(f"{who}: frames must be (B, 3, {image_size}, {image_size}), got {tuple(frames.shape)}")


def n_params(module: nn.Module) -> int:
    """Number of learnable parameters (BN gamma/beta included, running stats excluded)."""
    return sum(p.numel() for p in module.parameters())


def build_from(registry: dict, name: str, what: str, kw: dict):
    """Instantiate ``registry[name] = (cls, defaults)`` with ``kw`` over the defaults; ValueError listing names."""
    if name not in registry:
        raise ValueError(f"unknown {what} {name!r}; choose one of {sorted(registry)}")
    cls, defaults = registry[name]
    return cls(**{**defaults, **kw})
