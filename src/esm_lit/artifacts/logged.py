"""Log figures and tables to whatever loggers a Trainer has (W&B, TensorBoard, CSV).

* ``log_figure(trainer_or_loggers, key, png_path, step=None)``: W&B ``wandb.Image``, TensorBoard ``add_image``,
  CSV: a row ``key,step,path`` in ``<csv log dir>/figures.csv``.
* ``log_table(trainer_or_loggers, key, columns, rows, step=None)``: W&B ``log_table``, TensorBoard ``add_text``
  (a Markdown table), CSV: ``<csv log dir>/tables/<key>.csv`` listed in ``tables.csv``.

Both return the names of the loggers written to; they do nothing off rank 0.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger, WandbLogger
from lightning.pytorch.utilities import rank_zero_only

from esm_lit.artifacts.markdown import markdown_table
from esm_lit.atomic import write_text_atomic


def loggers_of(trainer_or_loggers: Any) -> list[Any]:
    if hasattr(trainer_or_loggers, "loggers"):
        return list(trainer_or_loggers.loggers)
    if isinstance(trainer_or_loggers, (list, tuple)):
        return list(trainer_or_loggers)
    return [trainer_or_loggers] if trainer_or_loggers is not None else []


def _safe(key: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in key)


def _append_row(path: Path, header: Sequence[str], row: Sequence[Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    new = not path.is_file()
    with open(path, "a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(header)
        w.writerow(row)


@rank_zero_only
def log_figure(trainer_or_loggers: Any, key: str, png_path: str | Path, step: int | None = None) -> list[str]:
    """Log the image file ``png_path`` (PNG/JPEG) under ``key``; returns the logger kinds written to."""
    png_path = Path(png_path)
    if not png_path.is_file():
        raise FileNotFoundError(f"log_figure({key!r}): {png_path} does not exist")
    done = []
    for lg in loggers_of(trainer_or_loggers):
        if isinstance(lg, WandbLogger):
            lg.log_image(key=key, images=[str(png_path)], step=step)
            done.append("wandb")
        elif isinstance(lg, TensorBoardLogger):
            import matplotlib.image as mpimg
            img = mpimg.imread(str(png_path))
            if img.dtype != np.uint8:
                img = (np.clip(img, 0, 1) * 255).astype(np.uint8)
            if img.ndim == 2:
                img = img[..., None]
            lg.experiment.add_image(key, img[..., :3], global_step=step or 0, dataformats="HWC")
            done.append("tensorboard")
        elif isinstance(lg, CSVLogger):
            _append_row(Path(lg.log_dir) / "figures.csv", ["key", "step", "path"], [key, step, str(png_path)])
            done.append("csv")
    return done


@rank_zero_only
def log_table(trainer_or_loggers: Any, key: str, columns: Sequence[str], rows: Iterable[Sequence[Any]],
              step: int | None = None) -> list[str]:
    """Log a table (``columns`` names, ``rows`` of values) under ``key``; returns the logger kinds written to."""
    columns, rows = list(columns), [list(r) for r in rows]
    if any(len(r) != len(columns) for r in rows):
        raise ValueError(f"log_table({key!r}): every row needs {len(columns)} values ({columns})")
    done = []
    for lg in loggers_of(trainer_or_loggers):
        if isinstance(lg, WandbLogger):
            lg.log_table(key=key, columns=columns, data=rows, step=step)
            done.append("wandb")
        elif isinstance(lg, TensorBoardLogger):
            lg.experiment.add_text(key, "\n".join(markdown_table(columns, rows)), global_step=step or 0)
            done.append("tensorboard")
        elif isinstance(lg, CSVLogger):
            path = Path(lg.log_dir) / "tables" / f"{_safe(key)}.csv"
            path.parent.mkdir(parents=True, exist_ok=True)
            buf = io.StringIO()
            w = csv.writer(buf)
            w.writerow(columns)
            w.writerows(rows)
            write_text_atomic(path, buf.getvalue())
            _append_row(Path(lg.log_dir) / "tables.csv", ["key", "step", "path"], [key, step, str(path)])
            done.append("csv")
    return done
