"""A CSV logger whose ``metrics.csv`` survives a resume, and the callback that keeps it exact.

Lightning's ``CSVLogger`` deletes ``metrics.csv`` when it starts in a folder that has one, so a resumed run loses
every row logged before the interruption. ``ResumableCSVLogger`` keeps the file and appends to it (its header
grows when new metric names appear, as Lightning's does).

A run killed after its last checkpoint has logged rows that the resumed run logs again. ``CSVRowsCallback``
flushes the logger whenever a checkpoint is written and records in the checkpoint the file's row count and the
logging step the run had reached (``checkpoint["esm_lit_csv"]``). Resuming from that checkpoint keeps those rows
and, of the later ones, those logged for an earlier step (the epoch-end rows Lightning writes just after the
epoch-end checkpoint, which the resumed run does not write again); the rest are the ones the resumed run logs
again, and they are cut. So a resumed run ends with exactly the rows of an uninterrupted one. Written by hand because Lightning has no
resume-aware CSV logger (its writer always starts from an empty file).
"""
from __future__ import annotations

import csv
import os
from typing import Any

import lightning as L
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter

from esm_lit.atomic import atomic_open

_STATE_KEY = "esm_lit_csv"


def _read_rows(path: str) -> tuple[list[str], list[dict[str, str]]]:
    if not os.path.isfile(path):
        return [], []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def _write_rows(path: str, header: list[str], rows: list[dict[str, str]]) -> None:
    """Rewrite ``path`` atomically."""
    with atomic_open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header)
        w.writeheader()
        w.writerows(rows)


def _step(row: dict[str, str]) -> float:
    try:
        return float(row.get("step") or "inf")
    except ValueError:
        return float("inf")


class _AppendingWriter(ExperimentWriter):
    """Lightning's writer, minus the deletion of an existing ``metrics.csv``: its header is read back instead, and
    the file's row count is kept (read once, then counted as rows are saved)."""

    def _check_log_dir_exists(self) -> None:
        header, rows = _read_rows(self.metrics_file_path)
        self.metrics_keys = sorted(set(self.metrics_keys) | set(header))
        self.rows_saved = len(rows)

    def save(self) -> None:
        n = len(self.metrics)
        super().save()
        self.rows_saved += n

    def truncate(self, n_rows: int, before_step: int) -> int:
        """Keep the first ``n_rows`` rows of ``metrics.csv`` and, after them, the rows whose step is below
        ``before_step``; drop unsaved rows. Returns how many rows were cut."""
        self.metrics = []
        header, rows = _read_rows(self.metrics_file_path)
        keep = rows[:n_rows] + [r for r in rows[n_rows:] if _step(r) < before_step]
        if len(keep) < len(rows):
            _write_rows(self.metrics_file_path, header, keep)
        self.rows_saved = len(keep)
        return len(rows) - len(keep)


class ResumableCSVLogger(CSVLogger):
    """``lightning.pytorch.loggers.CSVLogger`` that appends to an existing ``<save_dir>/<name>/<version>/metrics.csv``
    instead of deleting it. Same arguments as Lightning's."""

    @property
    def experiment(self) -> _AppendingWriter:
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = _AppendingWriter(log_dir=self.log_dir)
        return self._experiment


class CSVRowsCallback(Callback):
    """Records the CSV row count in every checkpoint and cuts ``metrics.csv`` back to it on resume (see module)."""

    @staticmethod
    def _csv_loggers(trainer: L.Trainer) -> list[ResumableCSVLogger]:
        return [lg for lg in trainer.loggers if isinstance(lg, ResumableCSVLogger)]

    def on_save_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict[str, Any]) -> None:
        loggers = self._csv_loggers(trainer)
        if loggers and trainer.is_global_zero:
            lg = loggers[0]
            lg.save()
            checkpoint[_STATE_KEY] = {"rows": lg.experiment.rows_saved,
                                      "step": int(trainer.fit_loop.epoch_loop._batches_that_stepped)}

    def on_load_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict[str, Any]) -> None:
        state = checkpoint.get(_STATE_KEY)
        if state is None or not trainer.is_global_zero:
            return
        for lg in self._csv_loggers(trainer):
            lg.experiment.truncate(int(state["rows"]), int(state["step"]))
