"""Image readers and writers that fail loudly: every problem raises ``SourceDataError`` (esm_lit.source_data)
naming the file."""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from esm_lit.atomic import write_bytes_atomic
from esm_lit.source_data import SourceDataError


def _imread(path: Path, flags: int) -> np.ndarray:
    if not path.is_file():
        raise SourceDataError(f"{path}: missing")
    buf = np.fromfile(str(path), dtype=np.uint8)
    img = cv2.imdecode(buf, flags) if buf.size else None
    if img is None:
        raise SourceDataError(f"{path}: unreadable image (empty, truncated or not an image)")
    return img


def read_rgb(path: str | os.PathLike, size_hw: tuple[int, int] | None = None) -> np.ndarray:
    """An RGB image as uint8 (H, W, 3); resized with area averaging to ``size_hw`` = (H, W) when given."""
    img = _imread(Path(path), cv2.IMREAD_COLOR)
    img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if size_hw is not None and tuple(img.shape[:2]) != tuple(size_hw):
        img = cv2.resize(img, (int(size_hw[1]), int(size_hw[0])), interpolation=cv2.INTER_AREA)
    return img


def read_gray(path: str | os.PathLike) -> np.ndarray:
    """An 8-bit grey image as uint8 (H, W)."""
    return _imread(Path(path), cv2.IMREAD_GRAYSCALE)


def read_png16(path: str | os.PathLike) -> np.ndarray:
    """A single-channel 16-bit PNG as uint16 (H, W); SourceDataError if it is not 16-bit single-channel."""
    path = Path(path)
    img = _imread(path, cv2.IMREAD_UNCHANGED)
    if img.dtype != np.uint16 or img.ndim != 2:
        raise SourceDataError(f"{path}: expected a single-channel 16-bit PNG, got dtype {img.dtype} "
                              f"shape {img.shape}")
    return img


def write_image_atomic(path: str | os.PathLike, img: np.ndarray) -> None:
    """Write an image (RGB uint8 (H, W, 3), grey uint8 or uint16 (H, W)) atomically; format from the suffix."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(path.suffix, img)
    if not ok:
        raise SourceDataError(f"{path}: could not encode image")
    write_bytes_atomic(path, buf.tobytes())
