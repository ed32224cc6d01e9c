"""``run_validate``/``run_test``/``run_predict``: evaluate a checkpoint on a datamodule (eval.yaml).

``ckpt_path``: a file, ``last``/``best`` of the run folder, or null (the freshly initialised model: baselines).
Returns {"metrics", "ckpt", "run_dir"} (predict: also "predictions", the list trainer.predict returned, and
the file they were saved to, ``<run folder>/predictions.pt``).
"""
from __future__ import annotations

from typing import Any

import torch
from omegaconf import DictConfig

from esm_lit.run.fit import scalar_metrics, setup_run
from esm_lit.run.instantiate import callbacks_from, datamodule_from, loggers_from, model_from, trainer_from
from esm_lit.run.logging_utils import log_hyperparameters
from esm_lit.run.run_dir import resolve_eval_ckpt, run_dir, write_result

STAGES = ("validate", "test", "predict")


def run_eval(cfg: DictConfig, stage: str) -> dict[str, Any]:
    if stage not in STAGES:
        raise ValueError(f"task={stage!r}: choose one of {STAGES}")
    folder = run_dir(cfg)
    ckpt = resolve_eval_ckpt(cfg, folder)
    setup_run(cfg)
    datamodule = datamodule_from(cfg)
    model = model_from(cfg)
    trainer = trainer_from(cfg, callbacks_from(cfg), loggers_from(cfg, folder))
    log_hyperparameters(trainer, cfg, model)
    result: dict[str, Any] = {"task": stage, "ckpt": ckpt, "run_dir": str(folder), "status": "ok"}
    if stage == "predict":
        preds = trainer.predict(model, datamodule=datamodule, ckpt_path=ckpt)
        path = folder / "predictions.pt"
        if trainer.is_global_zero:
            torch.save(preds, path)
        result.update(predictions=preds, predictions_path=str(path), metrics={})
    else:
        getattr(trainer, stage)(model, datamodule=datamodule, ckpt_path=ckpt)
        result["metrics"] = scalar_metrics(trainer)
    if trainer.is_global_zero:
        write_result(folder, {k: v for k, v in result.items() if k != "predictions"})
    return result


def run_validate(cfg: DictConfig) -> dict[str, Any]:
    return run_eval(cfg, "validate")


def run_test(cfg: DictConfig) -> dict[str, Any]:
    return run_eval(cfg, "test")


def run_predict(cfg: DictConfig) -> dict[str, Any]:
    return run_eval(cfg, "predict")
