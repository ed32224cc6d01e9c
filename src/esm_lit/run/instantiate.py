"""Objects from the composed config: datamodule, model, callbacks, loggers and trainer.

``checked_instantiate`` compares a node's keys with its ``_target_``'s ``__init__`` before building it, so a key the
class does not take fails with its config path and the accepted names, before any data is read.
"""
from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

import lightning as L
from hydra.errors import InstantiationException
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf

from esm_lit.run.value_checks import check_values
from esm_lit.run.wandb_runs import wandb_identity


def check_config(cfg: DictConfig) -> None:
    """Refuse, before anything is built, a config that could run code (``_target_`` outside the allowlist anywhere
    in the tree, call keys where they do not belong), a run name that could leave the log folder, or a bad value
    (``value_checks``: a required key unset, a batch size, learning rate or trainer setting out of range or of the
    wrong type, a map size the data does not have)."""
    from esm_lit.run.safe_config import check_targets
    check_targets(cfg)
    check_values(cfg)


def target_class(node: DictConfig, key: str) -> type:
    target = node.get("_target_")
    if not target:
        raise ValueError(f"{key}._target_ is not set")
    try:
        return get_class(target)
    except Exception as e:  # ImportError, AttributeError wrapped by hydra
        raise ValueError(f"{key}._target_={target} cannot be imported: {e}") from None


def check_kwargs(node: DictConfig, key: str) -> type:
    """Raise ValueError naming ``key.<name>`` for a config key the target's __init__ does not accept."""
    cls = target_class(node, key)
    params = inspect.signature(cls.__init__).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return cls
    accepted = [n for n in params if n != "self"]
    unknown = [k for k in node if not str(k).startswith("_") and k not in accepted]
    if unknown:
        raise ValueError(f"{key}.{unknown[0]}: {cls.__module__}.{cls.__qualname__} takes no argument "
                         f"{unknown[0]!r} (accepts {accepted})")
    return cls


def build(node: DictConfig, **kwargs: Any) -> Any:
    """``hydra.utils.instantiate(node, **kwargs)``, raising what the constructor raised (a ValueError naming a key
    stays a ValueError, one line on the command line) instead of Hydra's InstantiationException around it."""
    try:
        return instantiate(node, **kwargs)
    except InstantiationException as e:
        cause = e.__cause__
        if isinstance(cause, Exception):
            raise cause.with_traceback(cause.__traceback__) from None
        raise


def checked_instantiate(node: DictConfig, key: str) -> Any:
    check_kwargs(node, key)
    return build(node, _convert_="all")


def datamodule_from(cfg: DictConfig) -> L.LightningDataModule:
    return checked_instantiate(cfg.data, "data")


def model_from(cfg: DictConfig) -> L.LightningModule:
    return checked_instantiate(cfg.model, "model")


def accepted_keys(node: DictConfig, key: str) -> set[str]:
    """The keyword names ``node._target_``'s __init__ takes."""
    cls = target_class(node, key)
    return {n for n in inspect.signature(cls.__init__).parameters if n != "self"}


def callbacks_from(cfg: DictConfig) -> list[L.Callback]:
    out = []
    for name, node in (cfg.get("callbacks") or {}).items():
        if node is not None and "_target_" in node:
            out.append(checked_instantiate(node, f"callbacks.{name}"))
    return out


def loggers_from(cfg: DictConfig, folder: Path) -> list[Any]:
    """Loggers of ``cfg.logger``. A WandbLogger gets a W&B run of its own for this run (or sweep job, or resumed
    segment; see ``esm_lit.run.wandb_runs``), named and grouped so the segments of one run, the jobs of one sweep
    and the stages of one pipeline sit together."""
    out = []
    for name, node in (cfg.get("logger") or {}).items():
        if node is None or "_target_" not in node:
            continue
        if node._target_.endswith("WandbLogger"):
            node = OmegaConf.merge(node, wandb_identity(cfg, node, folder))
        out.append(checked_instantiate(node, f"logger.{name}"))
    return out


def trainer_from(cfg: DictConfig, callbacks: list, loggers: list) -> L.Trainer:
    """The Trainer of ``cfg.trainer``, writing checkpoints atomically and loading them weights-only
    (``esm_lit.run.checkpoint_io``). Without loggers (``logger=none``) a LearningRateMonitor, which only writes to
    loggers and refuses to run without one, is left out; with a resumable CSV logger, the callback that keeps its
    rows exact across a resume is added; so is ``LoggedMetricCheck`` on the metrics a fit is judged by."""
    from lightning.pytorch.callbacks import LearningRateMonitor, ModelCheckpoint

    from esm_lit.run.callbacks import LoggedMetricCheck, judged_metrics
    from esm_lit.run.checkpoint_io import AtomicCheckpointIO
    from esm_lit.run.csv_logger import CSVRowsCallback, ResumableCSVLogger

    check_kwargs(cfg.trainer, "trainer")
    if not loggers:
        callbacks = [c for c in callbacks if not isinstance(c, LearningRateMonitor)]
    if any(isinstance(lg, ResumableCSVLogger) for lg in loggers):
        callbacks = [*callbacks, CSVRowsCallback()]
    judged = judged_metrics(cfg, [c.monitor for c in callbacks if isinstance(c, ModelCheckpoint) and c.monitor])
    if judged:
        callbacks = [*callbacks, LoggedMetricCheck(judged)]
    plugins = list(cfg.trainer.get("plugins") or [])
    if plugins:
        raise ValueError("trainer.plugins: esm_lit sets the checkpoint plugin itself; other plugins are not supported")
    return build(cfg.trainer, callbacks=callbacks, logger=loggers if loggers else False,
                 plugins=[AtomicCheckpointIO()], _convert_="all")
