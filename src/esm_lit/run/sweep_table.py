"""The results table of a Hydra multirun: one row per job, the best run marked, failed/NaN jobs recorded.

Each job writes ``<sweep dir>/<job number>/result.json`` (run_fit/run_test, or the failure record of
``hydra_app``); ``write_sweep_table(sweep_dir, metric, mode)`` reads them with the job's overrides
(``.hydra/overrides.yaml``) and writes ``sweep_results.csv`` and ``sweep_results.md`` in the sweep folder.
``SweepTableCallback`` (hydra/default.yaml) calls it when the multirun ends, whatever the launcher.
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from esm_lit.atomic import write_text_atomic


def collect_jobs(sweep_dir: Path) -> list[dict[str, Any]]:
    rows = []
    for job in sorted((p for p in sweep_dir.iterdir() if p.is_dir() and p.name.isdigit()), key=lambda p: int(p.name)):
        overrides_file = job / ".hydra" / "overrides.yaml"
        overrides = yaml.safe_load(overrides_file.read_text()) if overrides_file.is_file() else []
        result_file = job / "result.json"
        result = json.loads(result_file.read_text()) if result_file.is_file() else {"status": "missing"}
        rows.append({"job": int(job.name), "overrides": " ".join(overrides or []), "result": result,
                     "dir": str(job)})
    return rows


def write_sweep_table(sweep_dir: str | Path, metric: str | None, mode: str = "min",
                      also: list[str] | None = None) -> tuple[Path, Path]:
    """Write sweep_results.csv/.md under ``sweep_dir``; returns their paths. Status: ok, nan, failed, missing.
    ``also``: more metric columns (a multi-objective search's ``sweep_metrics``); the best job is by ``metric``."""
    also = [m for m in (also or []) if m != metric]
    sweep_dir = Path(sweep_dir)
    jobs = collect_jobs(sweep_dir)
    for j in jobs:
        r = j["result"]
        value = r.get("metrics", {}).get(metric) if metric else None
        j["value"] = value
        j["status"] = r.get("status", "ok")
        if j["status"] == "ok" and metric and (value is None or not math.isfinite(value)):
            j["status"] = "nan"
    finite = [j for j in jobs if j["status"] == "ok" and j["value"] is not None]
    best = (min if mode == "min" else max)(finite, key=lambda j: j["value"]) if finite else None
    columns = ["job", "overrides", metric or "metric", *also, "status", "best", "error", "dir"]
    rows = [[j["job"], j["overrides"], "" if j["value"] is None else j["value"],
             *[j["result"].get("metrics", {}).get(m, "") for m in also], j["status"],
             "*" if j is best else "", j["result"].get("error", ""), j["dir"]] for j in jobs]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(columns)
    w.writerows(rows)
    csv_path, md_path = sweep_dir / "sweep_results.csv", sweep_dir / "sweep_results.md"
    write_text_atomic(csv_path, buf.getvalue())
    md = [f"# Sweep {sweep_dir.name}: {metric} ({mode}), best marked *", "",
          "| " + " | ".join(columns[:-1]) + " |", "|" + "---|" * (len(columns) - 1)]
    md += ["| " + " | ".join(str(v).replace("|", "\\|") for v in r[:-1]) + " |" for r in rows]
    write_text_atomic(md_path, "\n".join(md) + "\n")
    return csv_path, md_path


class SweepTableCallback(Callback):
    """Hydra callback: the sweep table at the end of every multirun."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        if sweep_dir.is_dir():
            csv_path, _ = write_sweep_table(sweep_dir, config.get("optimized_metric"),
                                            config.get("optimized_mode", "min"), config.get("sweep_metrics"))
            print(f"sweep table: {csv_path}")
