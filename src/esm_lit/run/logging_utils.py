"""Log hyperparameters to whatever loggers a Trainer has (W&B, TensorBoard, CSV).

Figures and tables: ``esm_lit.artifacts.logged`` (``log_figure``, ``log_table``).

* ``log_hyperparameters(trainer_or_loggers, cfg, model)``: the resolved config, flattened with ``/``, plus
  ``model/params_total``, ``model/params_trainable`` and ``model/params_frozen``.

All return the names of the loggers written to; they do nothing off rank 0.
"""
from __future__ import annotations

from typing import Any

from lightning.pytorch.utilities import rank_zero_only
from omegaconf import DictConfig, OmegaConf

from esm_lit.artifacts.logged import loggers_of


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts -> {"a/b": value}; lists become strings (every logger takes them)."""
    out: dict[str, Any] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}/"))
        return out
    if isinstance(d, (list, tuple)):
        return {prefix[:-1]: str(list(d))}
    return {prefix[:-1]: d}


def parameter_counts(model: Any) -> dict[str, int]:
    total = sum(p.numel() for p in model.parameters())
    trainable = sum(p.numel() for p in model.parameters() if p.requires_grad)
    return {"model/params_total": total, "model/params_trainable": trainable,
            "model/params_frozen": total - trainable}


@rank_zero_only
def log_hyperparameters(trainer_or_loggers: Any, cfg: DictConfig, model: Any) -> dict[str, Any]:
    """The run's resolved config (data, model, trainer, seed, names) and the model's parameter counts."""
    keep = {}
    for k in ("task", "experiment_name", "run_name", "seed", "ckpt_path", "optimized_metric", "data", "model",
              "trainer"):
        if k in cfg:
            v = cfg[k]
            keep[k] = OmegaConf.to_container(v, resolve=True) if isinstance(v, DictConfig) else v
    params = flatten(keep)
    params.update(parameter_counts(model))
    for lg in loggers_of(trainer_or_loggers):
        lg.log_hyperparams(params)
    return params
