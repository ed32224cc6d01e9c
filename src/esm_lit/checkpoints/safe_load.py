"""Checkpoints are read as data only: ``torch.load(weights_only=True)``, whatever the environment says.

A checkpoint is a pickle; with ``weights_only=False`` unpickling it can run any code its author chose (a class
whose ``__reduce__`` returns ``(os.system, ("...",))``). torch's default became ``weights_only=True`` in 2.6, but
``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD=1`` turns the default back off, and Lightning's ``trainer.fit/validate/test/
predict(ckpt_path=...)`` pass ``weights_only=None`` (the default) down to ``torch.load`` unless told otherwise
(``lightning/pytorch/trainer/connectors/checkpoint_connector.py`` ``resume_start`` ->
``strategy.load_checkpoint`` -> ``checkpoint_io.load_checkpoint`` -> ``lightning/fabric/utilities/cloud_io.py``
``_load`` -> ``torch.load(f, weights_only=weights_only)``).

torch 2.13 (``torch/serialization.py``, ``load``): the environment variable overrides only a *missing*
``weights_only``; an explicit ``weights_only=True`` stays True. Older torch releases that ``pyproject.toml`` may
allow are not guaranteed to behave so, so :func:`load_weights_only` also removes the variable from ``os.environ``
for the duration of the load (and puts it back), and always passes ``weights_only=True``.

Where Lightning loads: the most robust hook is the Trainer's CheckpointIO plugin, because every strategy-driven
load (explicit ``ckpt_path``, ``last``/``best``, auto-resume, SLURM ``hpc_ckpt_*``) goes through
``strategy.checkpoint_io.load_checkpoint`` whatever ``weights_only`` the caller passed.
``esm_lit.run.checkpoint_io.AtomicCheckpointIO.load_checkpoint`` calls :func:`load_weights_only`; the Trainer must
get that plugin. :func:`verify_checkpoint` is the early check (before any data is read or the model is built):
a refused or corrupt file raises :class:`CheckpointError`, one line naming the file and the reason.
"""
from __future__ import annotations

import os
import pickle
import re
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import torch

#: environment variables that could turn weights-only loading off (torch >= 2.5)
_UNSAFE_ENV = ("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD",)


class CheckpointError(ValueError):
    """A checkpoint that is not loadable as weights only (needs code to unpickle), or not a readable checkpoint."""


@contextmanager
def weights_only_environment() -> Iterator[None]:
    """``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` removed from ``os.environ`` inside the block, restored after it."""
    saved = {k: os.environ.pop(k) for k in _UNSAFE_ENV if k in os.environ}
    try:
        yield
    finally:
        os.environ.update(saved)


def _reason(e: BaseException) -> str:
    """One line from torch's multi-paragraph unpickling message."""
    text = str(e)
    m = re.search(r"GLOBAL ([\w.]+)", text)
    if m:
        return f"it needs {m.group(1)} to unpickle"
    boiler = ("Weights only load failed", "Please file an issue", "Check the documentation", "WeightsUnpickler error")
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.strip().startswith(boiler)]
    return f"{type(e).__name__}: {lines[0] if lines else type(e).__name__}"[:300]


def load_weights_only(path: str | os.PathLike, map_location: Any = "cpu") -> Any:
    """``torch.load(path, map_location, weights_only=True)`` with the unsafe override removed from the environment.

    Raises CheckpointError (one line, naming ``path``) for a missing file, a pickle that needs a global outside
    torch's weights-only allowlist, a TorchScript archive, or a corrupt/truncated file.
    """
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"{p}: checkpoint does not exist")
    with weights_only_environment():
        try:
            return torch.load(p, map_location=map_location, weights_only=True)
        except pickle.UnpicklingError as e:
            if re.search(r"GLOBAL [\w.]+", str(e)):
                raise CheckpointError(f"{p} is not a weights-only checkpoint: {_reason(e)}; refusing to load it"
                                      ) from None
            raise CheckpointError(f"{p} is not a readable checkpoint ({_reason(e)})") from None
        except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile, KeyError, AttributeError,
                TypeError) as e:
            if "TorchScript" in str(e):
                raise CheckpointError(f"{p} is a TorchScript archive, not a weights-only checkpoint; refusing to "
                                      f"load it") from None
            raise CheckpointError(f"{p} is not a readable checkpoint ({_reason(e)})") from None


def verify_checkpoint(path: str | os.PathLike) -> None:
    """Check that ``path`` loads with ``weights_only=True`` (whatever ``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` says)
    and holds a dict (a Lightning checkpoint); raise CheckpointError, one line naming the file, if not.
    Reads the whole file once (map_location="cpu")."""
    ckpt = load_weights_only(path, map_location="cpu")
    if not isinstance(ckpt, dict):
        raise CheckpointError(f"{Path(path)} is not a Lightning checkpoint: it holds a {type(ckpt).__name__}, "
                              f"not a dict")
