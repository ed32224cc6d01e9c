"""Callbacks for exact resume (last.ckpt every N steps and every epoch, the RNG states inside each checkpoint), and
the check that the metrics a run is judged by are logged (``LoggedMetricCheck``)."""
from __future__ import annotations

import random
from typing import Any, Iterable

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


class LoggedMetricCheck(Callback):
    """Fails with a ValueError naming the config key when a metric the run is judged by (``optimized_metric``,
    ``sweep_metrics``) is not among the names the system logs, at the earliest point that is known: a ``val/``
    name at the end of the first validation, the sanity check included (which names a validation logs follows
    from the system and its settings, not from the batches it saw); any other name at the end of the first
    training epoch after a validation (where Lightning's ModelCheckpoint would refuse its monitor with a
    traceback). Fitting only. names: (config key, metric name) pairs."""

    def __init__(self, names: Iterable[tuple[str, str]]):
        self.pending = list(names)
        self.validated = False

    def _check(self, trainer: L.Trainer, pl_module: L.LightningModule, val_only: bool) -> None:
        from lightning.pytorch.trainer.states import TrainerFn
        if trainer.state.fn != TrainerFn.FITTING or not self.pending:
            return
        logged = set(trainer.callback_metrics)
        for key, name in self.pending:
            if name in logged or (val_only and not name.startswith("val/")):
                continue
            stage = name.split("/", 1)[0] + "/" if "/" in name else ""
            shown = sorted(k for k in logged if stage and k.startswith(stage)) or sorted(logged)
            raise ValueError(f"{key}={name!r}: {type(pl_module).__name__} logs no such metric (it logs "
                             f"{', '.join(shown) or 'nothing'}); choose one of those")
        self.pending = [(k, n) for k, n in self.pending if n not in logged]

    def on_validation_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._check(trainer, pl_module, val_only=True)
        self.validated = self.validated or not trainer.sanity_checking

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self.validated:
            self._check(trainer, pl_module, val_only=False)


def judged_metrics(cfg: Any, monitors: Iterable[str]) -> list[tuple[str, str]]:
    """(config key, name) of the metrics a fit of ``cfg`` is judged by that ``LoggedMetricCheck`` checks: the
    ``val/`` ones of ``optimized_metric`` and ``sweep_metrics``, and any of them a ModelCheckpoint monitors
    (``monitors``)."""
    watched = set(monitors)
    named = [("optimized_metric", cfg.get("optimized_metric"))]
    named += [(f"sweep_metrics[{i}]", n) for i, n in enumerate(cfg.get("sweep_metrics") or [])]
    return [(k, n) for k, n in named if isinstance(n, str) and (n.startswith("val/") or n in watched)]
