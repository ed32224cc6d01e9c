"""Sweep stages of ``esm-lit reproduce``: the λ search and the loop-closure mask search, offline, at a small budget.

``sweep_lambda``: short ``train_bvu`` fits (Hydra multirun ``esm-lit fit -m ... model.lam=a,b,c``) from the
pretrained mapper, objective ``val/map_cor`` (paper-exact correlation of the 32-step map, maximised).
``sweep_masks``: ``esm-lit validate -m experiment=finetune_esmn ckpt_path=<finetuned> model.radius_m=...
model.recent_window=...`` (inference-time masks, no retraining), objectives ``val/lc_ap`` (loop-closure AP) and
``val/global_map_cor``. Jobs run in ``<out>/logs/sweep_<name>/reproduce/<job>/`` (``result.json`` +
``.hydra/overrides.yaml``, as any ``-m`` run); the stage writes ``<out>/sweeps/<name>/{table.csv,table.md,<name>.png}``.
Grid sizes and budgets: the preset's ``sweeps`` (``config.SweepBudget``).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from esm_lit.artifacts.files import new_figure, save_figure, write_table
from esm_lit.reproduce.context import Context, Stage
from esm_lit.run.sweep_table import collect_jobs

#: λ search: the swept key, its objective and direction, and the other metrics the table shows
LAMBDA_KEY = "model.lam"
LAMBDA_OBJECTIVE = ("val/map_cor", "max")
LAMBDA_METRICS = ("val/map_cor", "val/map_mse", "val/map_mi", "val/loss")
#: mask search: the two swept keys (rows, columns of the heatmaps) and the two objectives (both maximised)
MASK_KEYS = ("model.radius_m", "model.recent_window")
MASK_OBJECTIVES = (("val/lc_ap", "max"), ("val/global_map_cor", "max"))
MASK_METRICS = ("val/lc_ap", "val/global_map_cor", "val/global_map_mse", "val/global_map_mi")

#: sweep name -> (swept keys, metrics in the table, objectives (metric, mode))
SWEEPS: dict[str, tuple[tuple[str, ...], tuple[str, ...], tuple[tuple[str, str], ...]]] = {
    "lambda": ((LAMBDA_KEY,), LAMBDA_METRICS, (LAMBDA_OBJECTIVE,)),
    "masks": (MASK_KEYS, MASK_METRICS, MASK_OBJECTIVES),
}


def sweep_dir(ctx: Context, name: str) -> Path:
    """Where Hydra puts the sweep's jobs (``hydra.sweep.dir`` = log_dir/experiment_name/run_name)."""
    return ctx.logs / f"sweep_{name}" / "reproduce"


def out_dir(ctx: Context, name: str) -> Path:
    return ctx.out / "sweeps" / name


def _grid(values: list) -> str:
    if not values:
        raise ValueError("a sweep grid of the preset's sweeps is empty")
    return ",".join(str(v) for v in values)


def lambda_argv(c: Context) -> list[str]:
    """``esm-lit fit -m`` over λ: the train_bvu stage's settings, from the pretrained mapper, at the sweep budget."""
    b = c.preset.sweeps
    metric, mode = LAMBDA_OBJECTIVE
    return ["fit", "-m", *c.common("train_bvu"), f"data.root={c.data / 'maze'}", *c.preset.stages.get("train_bvu", []),
            f"model.init_from={c.ckpt('pretrain_bvu')}", *b.lambda_overrides, f"optimized_metric={metric}",
            f"optimized_mode={mode}", f"{LAMBDA_KEY}={_grid(b.lambda_values)}", "experiment_name=sweep_lambda"]


def masks_argv(c: Context) -> list[str]:
    """``esm-lit validate -m`` over radius x recent window on the fine-tuned ESMN (same settings as its fit)."""
    b = c.preset.sweeps
    metric, mode = MASK_OBJECTIVES[0]
    return ["validate", "-m", *c.common("finetune_esmn"), f"data.root={c.data / 'maze_long'}",
            *c.preset.stages.get("finetune_esmn", []), f"model.bvu_ckpt={c.ckpt('train_bvu')}",
            f"model.pu_ckpt={c.ckpt('pretrain_pu')}", f"model.corrector_ckpt={c.ckpt('pretrain_corrector')}",
            f"ckpt_path={c.ckpt('finetune_esmn')}", *b.mask_overrides, f"optimized_metric={metric}",
            f"optimized_mode={mode}", f"{MASK_KEYS[0]}={_grid(b.radius_values)}",
            f"{MASK_KEYS[1]}={_grid(b.recent_windows)}", "experiment_name=sweep_masks"]


def sweep_stages() -> list[Stage]:
    return [
        Stage("sweep_lambda", "sweep", lambda_argv, needs=("generate_maze", "pretrain_bvu")),
        Stage("sweep_masks", "sweep", masks_argv,
              needs=("generate_maze_long", "train_bvu", "pretrain_pu", "pretrain_corrector", "finetune_esmn")),
    ]


def _value(text: str) -> Any:
    try:
        f = float(text)
    except ValueError:
        return text
    return int(f) if f.is_integer() and "." not in text and "e" not in text.lower() else f


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def sweep_rows(jobs_dir: Path, keys: tuple[str, ...], metrics: tuple[str, ...]) -> list[dict[str, Any]]:
    """One dict per job of a multirun folder: ``job``, each swept key (from ``.hydra/overrides.yaml``), each metric
    (NaN when the job did not log it), ``status`` (ok | nan | failed | missing) and ``error``."""
    if not jobs_dir.is_dir():
        raise FileNotFoundError(f"sweep folder {jobs_dir} does not exist")
    rows = []
    for j in collect_jobs(jobs_dir):
        overrides = dict(o.split("=", 1) for o in j["overrides"].split() if "=" in o)
        missing = [k for k in keys if k not in overrides]
        if missing:
            raise ValueError(f"{j['dir']}/.hydra/overrides.yaml has no {missing} (not a job of this sweep)")
        res = j["result"]
        m = res.get("metrics", {}) or {}
        row: dict[str, Any] = {"job": j["job"], **{k: _value(overrides[k]) for k in keys}}
        for name in metrics:
            v = m.get(name)
            row[name] = float(v) if _finite(v) else float("nan")
        status = res.get("status", "ok")
        if status == "ok" and not all(_finite(row[name]) for name in metrics[:1]):
            status = "nan"
        row["status"], row["error"] = status, str(res.get("error", ""))
        rows.append(row)
    return rows


def best_row(rows: list[dict[str, Any]], metric: str, mode: str) -> dict[str, Any] | None:
    ok = [r for r in rows if r["status"] == "ok" and _finite(r.get(metric))]
    if not ok:
        return None
    return (max if mode == "max" else min)(ok, key=lambda r: r[metric])


def write_sweep(name: str, rows: list[dict[str, Any]], keys: tuple[str, ...], metrics: tuple[str, ...],
                objectives: tuple[tuple[str, str], ...], out: Path) -> dict[str, Any]:
    """``out/table.csv``, ``out/table.md`` and ``out/<name>.png``; returns what the report needs (JSON-able)."""
    metric, mode = objectives[0]
    best = best_row(rows, metric, mode)
    columns = ["job", *keys, *metrics, "status", "best", "error"]
    table = [[r["job"], *(r[k] for k in keys), *(r[m] for m in metrics), r["status"], "*" if r is best else "",
              r["error"][:200].replace("|", "/").replace("\n", " ")] for r in rows]
    title = f"Sweep {name}: {', '.join(keys)}; objective {metric} ({mode}), the best job marked in column best"
    paths = write_table(out, "table", columns, table, title=title)
    png = (plot_lambda if name == "lambda" else plot_masks)(rows, keys, objectives, out / f"{name}.png")
    return {"title": title, "columns": columns, "table": table, "objective": metric, "mode": mode,
            "best": {k: best[k] for k in (*keys, metric)} if best else None,
            "csv": str(paths["csv"]), "md": str(paths["md"]), "png": str(png)}


def plot_lambda(rows: list[dict[str, Any]], keys: tuple[str, ...], objectives: tuple[tuple[str, str], ...],
                path: Path) -> Path:
    """The objective against λ (one point per finished job; failed/NaN jobs left out)."""
    (key,), (metric, mode) = keys, objectives[0]
    pts = sorted((r[key], r[metric]) for r in rows if _finite(r[key]) and _finite(r[metric]))
    fig = new_figure(4.5, 3.2)
    ax = fig.add_subplot(1, 1, 1)
    if pts:
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-")
        best = (max if mode == "max" else min)(pts, key=lambda p: p[1])
        ax.plot([best[0]], [best[1]], "r*", markersize=14, label=f"best ({mode})")
        ax.legend(loc="best", fontsize=8)
    else:
        ax.text(0.5, 0.5, f"no job logged {metric}", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("λ (model.lam)")
    ax.set_ylabel(metric)
    ax.set_title(f"λ search: {metric} on validation")
    ax.grid(alpha=0.3)
    return save_figure(fig, path.parent, path.stem)


def grid_of(rows: list[dict[str, Any]], keys: tuple[str, str], metric: str) -> tuple[list, list, list[list[float]]]:
    """(row values, column values, values[i][j]) of ``metric`` over keys[0] x keys[1]; NaN where no job finished."""
    ys = sorted({r[keys[0]] for r in rows})
    xs = sorted({r[keys[1]] for r in rows})
    grid = [[float("nan")] * len(xs) for _ in ys]
    for r in rows:
        if r["status"] in ("ok", "nan") and _finite(r[metric]):
            grid[ys.index(r[keys[0]])][xs.index(r[keys[1]])] = r[metric]
    return ys, xs, grid


def plot_masks(rows: list[dict[str, Any]], keys: tuple[str, ...], objectives: tuple[tuple[str, str], ...],
               path: Path) -> Path:
    """Two heatmaps, one per objective (loop-closure AP, global map correlation), over radius x recent window."""
    fig = new_figure(5.0 * len(objectives), 3.8)
    for i, (metric, _) in enumerate(objectives):
        ys, xs, grid = grid_of(rows, (keys[0], keys[1]), metric)
        arr = np.asarray(grid, dtype=float)
        ax = fig.add_subplot(1, len(objectives), i + 1)
        im = ax.imshow(np.ma.masked_invalid(arr), cmap="viridis", origin="lower", aspect="auto")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        finite = arr[np.isfinite(arr)]
        mid = (finite.min() + finite.max()) / 2 if finite.size else 0.0
        for (yi, xi), v in np.ndenumerate(arr):
            ok = math.isfinite(v)
            ax.text(xi, yi, f"{v:.4f}" if ok else "n/a", ha="center", va="center", fontsize=8,
                    color="w" if ok and v < mid else "k")
        ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        ax.set_yticks(range(len(ys)), [f"{y:.2f}" if isinstance(y, float) else str(y) for y in ys])
        ax.set_xlabel(keys[1])
        ax.set_ylabel(keys[0])
        ax.set_title(metric)
    fig.subplots_adjust(wspace=0.5)
    return save_figure(fig, path.parent, path.stem)


def summarize(name: str, ctx: Context) -> dict[str, Any]:
    """After the multirun: the sweep's table and plot; RuntimeError naming the jobs that failed or the metric that
    no job logged (with the metrics the jobs did log)."""
    keys, metrics, objectives = SWEEPS[name]
    rows = sweep_rows(sweep_dir(ctx, name), keys, metrics)
    if not rows:
        raise RuntimeError(f"sweep {name}: no jobs in {sweep_dir(ctx, name)}")
    result = write_sweep(name, rows, keys, metrics, objectives, out_dir(ctx, name))
    failed = [r for r in rows if r["status"] in ("failed", "missing")]
    if failed:
        raise RuntimeError(f"sweep {name}: {len(failed)} of {len(rows)} jobs failed: "
                           + "; ".join(f"job {r['job']}: {r['error'] or r['status']}" for r in failed)[:2000])
    for metric, _ in objectives:
        if not any(_finite(r[metric]) for r in rows):
            logged = sorted({k for j in collect_jobs(sweep_dir(ctx, name)) for k in j["result"].get("metrics", {})})
            raise RuntimeError(f"sweep {name}: no job logged the objective {metric!r} (they logged {logged})")
    return result

