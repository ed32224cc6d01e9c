"""How the Trainer writes and reads checkpoints: atomically in the destination folder, weights-only on load.

Lightning's ``TorchCheckpointIO`` writes through an fsspec transaction, which for local files stages the bytes in
the system temporary folder and then *copies* them over: on a full disk the copy leaves a half-written checkpoint
under its final name. ``AtomicCheckpointIO`` writes ``<folder>/.<name>.tmp-<pid>`` beside the target, fsyncs it and
renames it over the target (``os.replace``, atomic on POSIX), so a checkpoint is either the old one or the new one.

Loads (``trainer.fit/validate/test/predict(ckpt_path=...)``, auto-resume from ``last.ckpt``) go through
``esm_lit.checkpoints.safe_load.load_weights_only``: ``torch.load(weights_only=True)`` whatever the environment says,
and a checkpoint that needs pickled code is refused in one line naming the file.
"""
from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any, Callable, Optional

import torch
from lightning.pytorch.plugins.io import TorchCheckpointIO

from esm_lit.atomic import write_bytes_atomic
from esm_lit.checkpoints import load_weights_only


class CheckpointWriteError(OSError):
    """A checkpoint could not be written (full disk, no permission); the previous file is untouched."""


class AtomicCheckpointIO(TorchCheckpointIO):
    """Atomic local checkpoint writes and weights-only loads (see the module docstring)."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path: Any, storage_options: Optional[Any] = None) -> None:
        if storage_options is not None:
            raise TypeError("AtomicCheckpointIO.save_checkpoint takes no storage_options")
        buf = io.BytesIO()
        torch.save(checkpoint, buf)
        target = Path(path)
        try:
            write_bytes_atomic(target, buf.getvalue())
        except OSError as e:
            raise CheckpointWriteError(e.errno, f"cannot write checkpoint {target}: {e.strerror or e}") from None

    def load_checkpoint(self, path: Any, map_location: Optional[Callable] = lambda storage, loc: storage,
                        weights_only: Optional[bool] = None) -> dict[str, Any]:
        return load_weights_only(path, map_location=map_location)

    def remove_checkpoint(self, path: Any) -> None:
        p = Path(path)
        if p.is_file():
            os.remove(p)
