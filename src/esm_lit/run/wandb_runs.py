"""One W&B run per run, per sweep job and per resumed segment, grouped so they read as one.

* A run (``esm-lit fit``/``test``...) gets a fresh W&B run id each time it starts, named
  ``<experiment_name>/<run_name>``. W&B offline cannot resume a run (an offline run cannot be continued by a later
  process), so a resumed run is a new offline run with the same name in the same group; ``wandb sync
  <run folder>/wandb/offline-run-*`` uploads every segment. The ids are appended to ``<run folder>/wandb_ids.txt``.
* The group is ``logger.wandb.group`` when set; else ``$ESM_LIT_WANDB_GROUP`` (``esm-lit reproduce`` sets it to
  its pipeline); else, in a ``-m`` sweep, the sweep folder ``<experiment_name>/<run_name>`` (each job is named
  ``.../<job number>``); else ``<experiment_name>/<run_name>``.
* ``finish_wandb(loggers)`` closes the run when the job ends, so the next run of the same process (a pipeline stage,
  the next sweep job) starts its own instead of reusing it (WandbLogger reuses ``wandb.run`` when one is open).
"""
from __future__ import annotations

import os
import uuid
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

IDS_FILE = "wandb_ids.txt"


def _sweep_job() -> str | None:
    """This job's number inside a Hydra ``-m`` sweep, or None outside one."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode
        hc = HydraConfig.get()
    except Exception:  # no Hydra (in-process call): not a sweep
        return None
    return str(hc.job.num) if hc.mode == RunMode.MULTIRUN else None


def wandb_identity(cfg: DictConfig, node: DictConfig, folder: Path) -> dict[str, Any]:
    """``id``, ``name`` and ``group`` for this run's WandbLogger (see the module docstring)."""
    base = f"{cfg.experiment_name}/{cfg.run_name}"
    job = _sweep_job()
    rid = node.get("id") or uuid.uuid4().hex[:12]
    group = node.get("group") or os.environ.get("ESM_LIT_WANDB_GROUP") or base
    name = node.get("name") or (f"{base}/{job}" if job is not None else base)
    if os.environ.get("LOCAL_RANK", "0") == "0":
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / IDS_FILE, "a") as f:
            f.write(f"{rid}\n")
    return {"id": rid, "name": name, "group": group, "resume": "allow"}


def finish_wandb(loggers: list[Any]) -> None:
    """Close the W&B run of any WandbLogger among ``loggers`` that started one."""
    from lightning.pytorch.loggers import WandbLogger
    for lg in loggers:
        if isinstance(lg, WandbLogger) and getattr(lg, "_experiment", None) is not None:
            lg.experiment.finish()
