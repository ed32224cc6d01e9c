"""Figure-5 style curves: plot per-step map-metric curves (PNG) and read/write them as CSV.

A *series* is the output of ``esm_lit.metrics.MapCurves.compute()`` (or ``map_curves``): {metric: mean (T,),
metric_std: std (T,), metric_nan_count: (T,), "count": (T,)}, tensors or arrays. *Chance* maps a metric to a flat
value (drawn dashed), e.g. the mean of ``random_map_null`` over the test set.
"""
from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from esm_lit.atomic import atomic_open

TITLES = {
    "mse": "(a) normalized Mean Squared Error",
    "cor": "(b) Correlation",
    "mi": "(c) Mutual Information (bits)",
    "mi_binned": "Binned MI, Miller-Madow (bits)",
}
CSV_FIELDS = ("metric", "series", "n_rows", "t", "mean", "std_ddof1", "nan_count")


def _array(x) -> np.ndarray:
    return np.asarray(x.detach().cpu() if hasattr(x, "detach") else x, dtype=np.float64).reshape(-1)


def plot_map_curves(
    series: Mapping[str, Mapping[str, object]],
    path: str | Path,
    metrics: Sequence[str] = ("mse", "cor", "mi"),
    chance: Mapping[str, float] | None = None,
    titles: Mapping[str, str] | None = None,
    colors: Mapping[str, str] | None = None,
    dpi: int = 120,
) -> Path:
    """Draw one panel per metric (value vs step t = 1..T, error bars = std, one line per series, chance dashed).

    Args:
        series: {label: curves} with curves[metric] (T,) and optionally curves[metric + "_std"] (T,).
        path: PNG file to write (parent folders are created).
        metrics: the panels, in order. chance: {metric: value}, a horizontal dashed line labelled "Chance".
        titles: panel titles by metric (defaults follow the paper's Figure 5).
        colors: {label: matplotlib colour}; the paper uses red/blue for ESMN maze/indoor, green/cyan for BiClassi.

    Returns:
        the written path.
    """
    if not series:
        raise ValueError("no series to plot")
    titles = {**TITLES, **(titles or {})}
    fig = Figure(figsize=(4.2 * len(metrics), 3.6), dpi=dpi)
    FigureCanvasAgg(fig)
    for i, metric in enumerate(metrics):
        ax = fig.add_subplot(1, len(metrics), i + 1)
        for label, curves in series.items():
            if metric not in curves:
                raise ValueError(f"series {label!r} has no curve {metric!r}; it has {sorted(curves)}")
            mean = _array(curves[metric])
            std = _array(curves[f"{metric}_std"]) if f"{metric}_std" in curves else None
            ax.errorbar(np.arange(1, mean.size + 1), mean, yerr=std, label=label, capsize=2, marker=".", lw=1,
                        color=(colors or {}).get(label))
        if chance and metric in chance:
            ax.axhline(float(chance[metric]), ls="--", color="magenta", lw=1, label="Chance")
        ax.set_xlabel("time step t")
        ax.set_title(titles.get(metric, metric), fontsize=9)
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path


def write_curves_csv(
    path: str | Path,
    series: Mapping[str, Mapping[str, object]],
    metrics: Sequence[str] | None = None,
    chance: Mapping[str, tuple[float, float, int]] | None = None,
) -> Path:
    """Write curves as rows ``metric,series,n_rows,t,mean,std_ddof1,nan_count`` (t = 1..T).

    ``metrics`` defaults to every curve of each series (keys without a ``_std``/``_nan_count`` suffix, not
    "count"). ``chance``: {metric: (mean, std, n)} written as series "Chance" with t = "all", like the authors'
    derived/fig5_curves.csv.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_FIELDS)
        for label, curves in series.items():
            names = metrics or [k for k in curves if k != "count" and not k.endswith(("_std", "_nan_count"))]
            count = _array(curves["count"]) if "count" in curves else None
            for metric in names:
                mean = _array(curves[metric])
                std = _array(curves.get(f"{metric}_std", np.full(mean.size, np.nan)))
                nan = _array(curves.get(f"{metric}_nan_count", np.zeros(mean.size)))
                for t in range(mean.size):
                    n = "" if count is None else int(count[t])
                    w.writerow([metric, label, n, t + 1, repr(float(mean[t])), repr(float(std[t])), int(nan[t])])
        for metric, (mean, std, n) in (chance or {}).items():
            w.writerow([metric, "Chance", int(n), "all", repr(float(mean)), repr(float(std)), 0])
    return path


def read_curves_csv(path: str | Path) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, float]]:
    """Read a curves CSV (this module's or the authors' derived/fig5_curves.csv).

    Returns (series, chance): series {label: {metric: mean (T,), metric_std: (T,), "count": (T,)}} ordered by t,
    chance {metric: mean} from the rows with t = "all".
    """
    series: dict[str, dict[str, list]] = {}
    chance: dict[str, float] = {}
    with Path(path).open(newline="") as f:
        for row in csv.DictReader(f):
            if row["t"] == "all":
                chance[row["metric"]] = float(row["mean"])
                continue
            curves = series.setdefault(row["series"], {})
            for key, value in ((row["metric"], row["mean"]), (f"{row['metric']}_std", row["std_ddof1"]),
                               ("count", row["n_rows"] or "nan")):
                curves.setdefault(key, {})[int(row["t"])] = float(value)
    return ({label: {k: np.array([v[t] for t in sorted(v)]) for k, v in curves.items()}
             for label, curves in series.items()}, chance)
