"""Callbacks for exact resume: last.ckpt every N steps and every epoch, and the RNG states inside each checkpoint."""
from __future__ import annotations

import random
from typing import Any

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint


class PeriodicLastCheckpoint(ModelCheckpoint):
    """Writes ``<dirpath>/last.ckpt`` every ``every_n_train_steps`` optimizer steps and at the end of every training
    epoch (after validation), and nothing else; the best-by-metric checkpoint is a separate ModelCheckpoint."""

    def __init__(self, dirpath: str, every_n_train_steps: int = 200):
        super().__init__(dirpath=dirpath, save_last=True, save_top_k=0, monitor=None,
                         every_n_train_steps=every_n_train_steps)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        # Always, even when the step save just wrote last.ckpt at this global step: that one was taken mid-epoch,
        # and resuming from it would replay the epoch's end (one extra epoch of steps on every re-run).
        from lightning.pytorch.trainer.states import TrainerFn
        if trainer.fast_dev_run or trainer.sanity_checking or trainer.state.fn != TrainerFn.FITTING:
            return
        self._save_last_checkpoint(trainer, self._monitor_candidates(trainer))


class RNGStateCallback(Callback):
    """Saves the python, numpy and torch (CPU, and CUDA when present) RNG states in checkpoints and restores them
    on resume, so a resumed run draws the same random numbers as an uninterrupted one. Everything is stored as
    tensors, ints and lists (``torch.load(weights_only=True)`` reads it)."""

    def state_dict(self) -> dict[str, Any]:
        version, state, gauss = random.getstate()
        name, keys, pos, has_gauss, cached = np.random.get_state()
        out = {"python": [version, list(state), gauss], "numpy_keys": torch.from_numpy(keys.astype(np.int64)),
               "numpy": [name, int(pos), int(has_gauss), float(cached)], "torch": torch.get_rng_state()}
        if torch.cuda.is_available() and torch.cuda.is_initialized():
            out["cuda"] = torch.cuda.get_rng_state_all()
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        version, st, gauss = state["python"]
        random.setstate((version, tuple(st), gauss))
        name, pos, has_gauss, cached = state["numpy"]
        np.random.set_state((name, state["numpy_keys"].numpy().astype(np.uint32), pos, has_gauss, cached))
        torch.set_rng_state(state["torch"])
        if "cuda" in state and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda"])
