"""What a run prints: a TQDM bar on a terminal, one plain line per epoch when stderr is a file.

* ``ProgressBar``: Lightning's ``TQDMProgressBar`` while stderr is a terminal; otherwise (a log file, a pipe, CI)
  the bar is off, so no ``\\r`` redraws or cursor escapes reach the file, and each training epoch ends with one
  line ``epoch E/N: S steps, <metric>=<value> ..., T s`` on stderr (rank 0). ``plain=true|false`` forces a mode.

Lightning's product tips are dropped by ``esm_lit.run.product_tips``.
"""
from __future__ import annotations

import sys
import time
from typing import Any

import lightning as L
from lightning.pytorch.callbacks import TQDMProgressBar

class ProgressBar(TQDMProgressBar):
    """TQDM on a terminal; in a file one line per training epoch. ``plain``: None = decide by ``sys.stderr.isatty()``."""

    def __init__(self, refresh_rate: int = 1, process_position: int = 0, leave: bool = False,
                 plain: bool | None = None):
        super().__init__(refresh_rate=refresh_rate, process_position=process_position, leave=leave)
        self.plain = not _is_terminal(sys.stderr) if plain is None else bool(plain)
        self._epoch_start = 0.0
        self._epoch_step = 0
        if self.plain:
            self.disable()

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        super().on_train_epoch_start(trainer, pl_module)
        self._epoch_start, self._epoch_step = time.perf_counter(), trainer.global_step

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        super().on_train_epoch_end(trainer, pl_module)
        if self.plain and trainer.is_global_zero:
            print(epoch_line(trainer, trainer.global_step - self._epoch_step,
                             time.perf_counter() - self._epoch_start), file=sys.stderr, flush=True)


def epoch_line(trainer: L.Trainer, steps: int, seconds: float) -> str:
    """``epoch 2/10: 40 steps, train/loss=0.0123 val/loss=0.0456, 3.2 s`` (scalar callback metrics, sorted)."""
    metrics = []
    for key in sorted(trainer.callback_metrics):
        value = trainer.callback_metrics[key]
        if getattr(value, "numel", lambda: 1)() == 1:
            metrics.append(f"{key}={float(value):.4g}")
    total = "?" if trainer.max_epochs in (None, -1) else str(trainer.max_epochs)
    shown = f", {' '.join(metrics)}" if metrics else ""
    return f"epoch {trainer.current_epoch + 1}/{total}: {steps} steps{shown}, {seconds:.1f} s"


def _is_terminal(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # replaced or closed stream
        return False
