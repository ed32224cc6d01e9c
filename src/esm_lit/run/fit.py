"""``esm-lit fit``: train one experiment; ``run_fit(cfg)`` is the same in-process (``esm-lit reproduce`` chains it).

Resume: with a fixed ``run_name`` the run folder is stable, so running the same command again continues from
``<run folder>/checkpoints/last.ckpt`` (``resume=true``, the default; a new W&B offline run in the same group, see
``wandb_runs``); ``ckpt_path=last``
insists on it, ``ckpt_path=PATH`` resumes from a file. The RNG states and the position inside the epoch are in the
checkpoint, so an interrupted run ends with the same weights as an uninterrupted one (CPU, deterministic ops).
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import lightning as L
import torch
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from lightning.pytorch.callbacks import ModelCheckpoint
from omegaconf import DictConfig

from esm_lit.run.callbacks import PeriodicLastCheckpoint
from esm_lit.run.ckpt_settings import check_resume, data_image_size_follows, source_image_size, task_overrides
from esm_lit.run.instantiate import (callbacks_from, check_config, datamodule_from, loggers_from, model_from,
                                     trainer_from)
from esm_lit.run.logging_utils import log_hyperparameters
from esm_lit.run.run_dir import (holds_only_hydra_files, last_checkpoint, remove_failed_start, resolve_fit_ckpt,
                                 run_dir, write_result)
from esm_lit.run.value_checks import check_map_size
from esm_lit.checkpoints import load_weights_only
from esm_lit.run.wandb_runs import finish_wandb


def scalar_metrics(trainer: L.Trainer) -> dict[str, float]:
    return {k: float(v) for k, v in trainer.callback_metrics.items() if torch.as_tensor(v).numel() == 1}


def setup_run(cfg: DictConfig) -> None:
    L.seed_everything(cfg.seed, workers=True)
    if cfg.get("float32_matmul_precision"):
        torch.set_float32_matmul_precision(cfg.float32_matmul_precision)


def run_fit(cfg: DictConfig) -> dict[str, Any]:
    """Train ``cfg`` (a composed train.yaml). Returns {"metrics", "best_ckpt", "last_ckpt", "run_dir",
    "resumed_from"}; also written to ``<run folder>/result.json``. Config errors raise before any data is read.

    Resuming checks the checkpoint first: weights-only (``esm_lit.checkpoints``) and trained with the same model and
    data settings (``ckpt_settings.check_resume``). A run that is already finished (resuming trains no step) leaves
    its ``result.json`` as it was and returns it.

    A fit that fails before its first optimizer step in a folder that held only Hydra's files removes the folder
    (``run_dir.remove_failed_start``), except inside a sweep, which records the failed job there."""
    check_config(cfg)
    data_image_size_follows(cfg, source_image_size(cfg.model), task_overrides())
    folder = run_dir(cfg)
    was_unused = holds_only_hydra_files(folder)
    started: list[L.Trainer] = []
    try:
        return _fit_in(cfg, folder, started)
    except Exception:
        if not _in_sweep() and "LOCAL_RANK" not in os.environ:  # rank 0 of a single run
            remove_failed_start(folder, was_unused, started[0].global_step if started else 0)
        raise


def _in_sweep() -> bool:
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def _fit_in(cfg: DictConfig, folder: Path, started: list[L.Trainer]) -> dict[str, Any]:
    """``run_fit`` in ``folder``; the Trainer, once made, is appended to ``started``."""
    ckpt = resolve_fit_ckpt(cfg, folder)
    checkpoint = load_weights_only(ckpt) if ckpt else None
    setup_run(cfg)
    datamodule = datamodule_from(cfg)
    model = model_from(cfg)
    check_map_size(cfg, model.hparams.get("map_size"), followed=True)  # also one followed from a checkpoint
    if checkpoint is not None:
        check_resume(ckpt, checkpoint, dict(model.hparams), dict(getattr(datamodule, "hparams", {}) or {}))
    callbacks = callbacks_from(cfg)
    loggers = loggers_from(cfg, folder)
    try:
        trainer = trainer_from(cfg, callbacks, loggers)
        started.append(trainer)
        log_hyperparameters(trainer, cfg, model)
        trainer.fit(model, datamodule=datamodule, ckpt_path=ckpt)
        previous = folder / "result.json"
        if checkpoint is not None and trainer.global_step == checkpoint.get("global_step") and previous.is_file():
            old = json.loads(previous.read_text())
            if old.get("task") == "fit" and old.get("status") == "ok":
                print(f"esm-lit fit: {folder} is already finished at step {trainer.global_step}; result.json "
                      f"kept as it was", file=sys.stderr)
                return old
        metrics = scalar_metrics(trainer)
        best = next((c.best_model_path for c in trainer.checkpoint_callbacks
                     if isinstance(c, ModelCheckpoint) and not isinstance(c, PeriodicLastCheckpoint)
                     and c.best_model_path), "")
        if cfg.get("test_after_fit"):
            trainer.test(model, datamodule=datamodule, ckpt_path=best or None)
            metrics.update(scalar_metrics(trainer))
    finally:
        finish_wandb(loggers)
    last = last_checkpoint(folder)
    result = {"task": "fit", "metrics": metrics, "best_ckpt": best or None,
              "last_ckpt": str(last) if last.is_file() else None, "run_dir": str(folder), "resumed_from": ckpt,
              "status": "ok"}
    if trainer.is_global_zero:
        write_result(folder, result)
    return result


def main(argv: list[str]) -> int:
    from esm_lit.run.hydra_app import hydra_run
    return hydra_run("fit", "train", run_fit, argv)
