"""The one atomic-write helper: a file is either its old content or its complete new content, never half.

Each write goes to a temporary file in the destination folder (``.<name>.tmp-<pid>-<random>``, same filesystem),
is flushed and fsynced, then renamed over the target with ``os.replace`` (atomic on POSIX and Windows). On any
error the temporary file is removed and the target is left as it was.
"""
from __future__ import annotations

import contextlib
import os
import uuid
from pathlib import Path
from typing import IO, Iterator


def temp_files(path: str | os.PathLike) -> list[Path]:
    """The temporary files that interrupted atomic writes of ``path`` left beside it."""
    target = Path(path)
    return sorted(target.parent.glob(f".{target.name}.tmp-*"))


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """``open(tmp, mode)`` that becomes ``path`` when the block ends without an exception. ``mode``: "w" or "wb"."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open: mode must be 'w' or 'wb', not {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:6]}")
    try:
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_open(path, "wb") as f:
        f.write(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    with atomic_open(path, "w") as f:
        f.write(text)
    return Path(path)
