"""``run_validate``/``run_test``/``run_predict``: evaluate a checkpoint on a datamodule (eval.yaml).

``ckpt_path``: a file or ``last``/``best`` of the run folder; the model is built with the checkpoint's saved
settings (``ckpt_settings``). Required for a model with trainable parameters; ``ckpt_path=untrained`` evaluates
the freshly initialised model on purpose.
Returns {"metrics", "ckpt", "run_dir"} (predict: also "predictions", the list trainer.predict returned, and
the file they were saved to, ``<run folder>/predictions.pt``).
"""
from __future__ import annotations

from typing import Any

import torch
from omegaconf import DictConfig, open_dict

from esm_lit.atomic import atomic_open
from esm_lit.run.fit import scalar_metrics, setup_run
from esm_lit.run.ckpt_settings import (data_image_size_follows, explicit_model_keys, model_node_for_checkpoint,
                                       task_overrides)
from esm_lit.run.instantiate import (accepted_keys, callbacks_from, check_config, datamodule_from, loggers_from,
                                     model_from, target_class, trainer_from)
from esm_lit.run.logging_utils import log_hyperparameters
from esm_lit.run.run_dir import UNTRAINED, resolve_eval_ckpt, run_dir, write_result
from esm_lit.run.value_checks import check_map_size
from esm_lit.checkpoints import load_weights_only
from esm_lit.run.wandb_runs import finish_wandb

STAGES = ("validate", "test", "predict")


def run_eval(cfg: DictConfig, stage: str) -> dict[str, Any]:
    if stage not in STAGES:
        raise ValueError(f"task={stage!r}: choose one of {STAGES}")
    check_config(cfg)
    folder = run_dir(cfg)
    ckpt = resolve_eval_ckpt(cfg, folder)
    if ckpt is not None:
        checkpoint = load_weights_only(ckpt)
        overrides = task_overrides()
        accepted = accepted_keys(cfg.model, "model")
        node = model_node_for_checkpoint(cfg.model, ckpt, checkpoint, accepted,
                                         accepted if overrides is None else explicit_model_keys(overrides),
                                         getattr(target_class(cfg.model, "model"), "EVAL_SETTINGS", ()))
        data_image_size_follows(cfg, node.get("image_size"), overrides)
        with open_dict(cfg):  # what is built is what is logged
            cfg.model = node
    setup_run(cfg)
    datamodule = datamodule_from(cfg)
    model = model_from(cfg)
    check_map_size(cfg, model.hparams.get("map_size"), followed=True)  # the checkpoint's, when it has one
    if ckpt is None and cfg.get("ckpt_path") != UNTRAINED and any(p.requires_grad for p in model.parameters()):
        raise ValueError(f"ckpt_path is required for esm-lit {stage} of a trainable model "
                         f"({cfg.model._target_}): give a checkpoint file or last/best of the run folder, or "
                         f"ckpt_path={UNTRAINED} to evaluate the freshly initialised model")
    loggers = loggers_from(cfg, folder)
    try:
        trainer = trainer_from(cfg, callbacks_from(cfg), loggers)
        log_hyperparameters(trainer, cfg, model)
        result: dict[str, Any] = {"task": stage, "ckpt": ckpt, "run_dir": str(folder), "status": "ok"}
        if stage == "predict":
            preds = trainer.predict(model, datamodule=datamodule, ckpt_path=ckpt)
            path = folder / "predictions.pt"
            if trainer.is_global_zero:
                with atomic_open(path, "wb") as f:
                    torch.save(preds, f)
            result.update(predictions=preds, predictions_path=str(path), metrics={})
        else:
            getattr(trainer, stage)(model, datamodule=datamodule, ckpt_path=ckpt)
            result["metrics"] = scalar_metrics(trainer)
    finally:
        finish_wandb(loggers)
    if trainer.is_global_zero:
        write_result(folder, {k: v for k, v in result.items() if k != "predictions"})
    return result


def run_validate(cfg: DictConfig) -> dict[str, Any]:
    return run_eval(cfg, "validate")


def run_test(cfg: DictConfig) -> dict[str, Any]:
    return run_eval(cfg, "test")


def run_predict(cfg: DictConfig) -> dict[str, Any]:
    return run_eval(cfg, "predict")
