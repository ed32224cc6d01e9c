"""Camera frames as the networks see them: uint8 RGB -> float32 (3, S, S) in [-1, 1] (paper Sec. III-F).

The DataModules' rule (cv2.INTER_AREA when the stored size differs, then x / 127.5 - 1), for the code paths that
receive raw frames one at a time: the streaming API and the loop-closure describers. It is kept here rather than
imported from ``data_modules`` so that inference never imports Lightning; tests/runtime/test_preprocess.py checks
that both give identical tensors.
"""
from __future__ import annotations

import cv2
import numpy as np
import torch


def frames_to_network(frames: np.ndarray | torch.Tensor, image_size: int) -> torch.Tensor:
    """frames: uint8 (H, W, 3) or (B, H, W, 3) RGB, or an already-converted float tensor (..., 3, S, S).

    Returns float32 (B, 3, S, S) (or (3, S, S) for a single frame) in [-1, 1], S = ``image_size``.
    """
    if isinstance(frames, torch.Tensor) and frames.is_floating_point():
        if frames.shape[-3:] != (3, image_size, image_size):
            raise ValueError(f"float frames must be (..., 3, {image_size}, {image_size}); got {tuple(frames.shape)}")
        return frames.float()
    a = frames.cpu().numpy() if isinstance(frames, torch.Tensor) else np.asarray(frames)
    if a.dtype != np.uint8 or a.shape[-1] != 3 or a.ndim not in (3, 4):
        raise ValueError(f"frames must be uint8 (H, W, 3) or (B, H, W, 3) RGB; got {a.dtype} {a.shape}")
    single = a.ndim == 3
    a = a[None] if single else a
    if a.shape[1:3] != (image_size, image_size):
        a = np.stack([cv2.resize(f, (image_size, image_size), interpolation=cv2.INTER_AREA) for f in a])
    a = np.ascontiguousarray(a)
    if not a.flags.writeable:  # memory-mapped episode frames: torch only wraps writable memory (the copy is uint8)
        a = a.copy()
    t = torch.from_numpy(a).permute(0, 3, 1, 2).float().div_(127.5).sub_(1.0)
    return t[0] if single else t


def network_to_uint8(frames: torch.Tensor) -> np.ndarray:
    """Inverse for display: float (..., 3, S, S) in [-1, 1] -> uint8 (..., S, S, 3)."""
    a = ((frames.detach().cpu().float() + 1.0) * 127.5).round().clamp(0, 255).to(torch.uint8)
    return a.movedim(-3, -1).numpy()
