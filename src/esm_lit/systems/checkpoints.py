"""Loading sub-network weights out of Lightning checkpoints by state-dict prefix, with strict key checks.

``load_prefixed(module, path, prefix)`` takes the entries of ``checkpoint["state_dict"]`` whose keys start with
``prefix`` (e.g. ``"bvu.mapper."`` from a ``BVUPerFrameSystem`` checkpoint), strips the prefix and loads them into
``module``; a missing or unexpected key raises ``KeyError`` naming the key and the file. Checkpoints are read with
``torch.load(weights_only=True)``.
"""
from __future__ import annotations

import os
from pathlib import Path

import torch
from torch import nn


def read_state_dict(path: str | os.PathLike) -> dict[str, torch.Tensor]:
    """``state_dict`` of a Lightning checkpoint (or a bare state dict file); errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint file not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - re-raised with the file name
        raise ValueError(f"{path}: not loadable with torch.load(weights_only=True) ({e})") from None
    sd = ckpt.get("state_dict", ckpt) if isinstance(ckpt, dict) else None
    if not isinstance(sd, dict):
        raise ValueError(f"{path}: holds no state_dict")
    return sd


def load_prefixed(module: nn.Module, path: str | os.PathLike, prefix: str) -> None:
    """Load the ``prefix``-ed entries of the checkpoint at ``path`` into ``module`` (strict key checks)."""
    sd = read_state_dict(path)
    sub = {k[len(prefix):]: v for k, v in sd.items() if k.startswith(prefix)}
    if not sub:
        heads = sorted({k.split(".")[0] + "." for k in sd})
        raise KeyError(f"{path}: no state-dict keys start with {prefix!r} (prefixes there: {heads})")
    own = module.state_dict()
    missing = sorted(set(own) - set(sub))
    unexpected = sorted(set(sub) - set(own))
    if missing or unexpected:
        raise KeyError(f"{path}: loading {prefix!r} into {type(module).__name__}: missing keys "
                       f"{[prefix + k for k in missing]}, unexpected keys {[prefix + k for k in unexpected]}")
    bad = [k for k in own if own[k].shape != sub[k].shape]
    if bad:
        k = bad[0]
        raise KeyError(f"{path}: {prefix + k} has shape {tuple(sub[k].shape)}, the module expects "
                       f"{tuple(own[k].shape)}")
    module.load_state_dict(sub, strict=True)
