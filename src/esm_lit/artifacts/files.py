"""Writing evaluation outputs into a run folder: tables as CSV + Markdown, figures as PNG (atomically), and
logging them through ``artifacts.logged`` when a Trainer or loggers are given."""
from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from esm_lit.artifacts.logged import log_figure, log_table
from esm_lit.artifacts.markdown import markdown_table
from esm_lit.atomic import write_bytes_atomic


def _fmt(v: Any) -> str:
    return f"{v:.4f}" if isinstance(v, float) else str(v)


def write_table(out_dir: str | os.PathLike, name: str, columns: Sequence[str], rows: Iterable[Sequence[Any]],
                loggers: Any = None, title: str | None = None) -> dict[str, Path]:
    """``<out_dir>/<name>.csv`` and ``<name>.md`` (a Markdown table, floats to 4 decimals); logs it as ``name``."""
    rows = [list(r) for r in rows]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(columns)
    w.writerows(rows)
    out = Path(out_dir)
    md = ([f"### {title}", ""] if title else []) + markdown_table(columns, rows, _fmt)
    paths = {"csv": write_bytes_atomic(out / f"{name}.csv", buf.getvalue().encode()),
             "md": write_bytes_atomic(out / f"{name}.md", ("\n".join(md) + "\n").encode())}
    if loggers is not None:
        log_table(loggers, name, list(columns), rows)
    return paths


def new_figure(width: float, height: float, dpi: int = 110) -> Figure:
    """A matplotlib Figure with an Agg canvas (no pyplot state)."""
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, out_dir: str | os.PathLike, name: str, loggers: Any = None) -> Path:
    """``<out_dir>/<name>.png`` written atomically; logged as ``name`` when loggers are given."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    path = write_bytes_atomic(Path(out_dir) / f"{name}.png", buf.getvalue())
    if loggers is not None:
        log_figure(loggers, name, path)
    return path
