"""The run folder ``<log_dir>/<experiment_name>/<run_name>`` and what lives in it.

::

    <run folder>/checkpoints/last.ckpt   resume point (every N steps and every epoch)
    <run folder>/checkpoints/best-*.ckpt best by ``optimized_metric``
    <run folder>/wandb_ids.txt           the W&B run id of each segment (one offline run per start)
    <run folder>/result.json             what run_fit/run_test returned (metrics, checkpoints, status)
    <run folder>/.hydra/                 the composed config and overrides
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from esm_lit.atomic import write_text_atomic

LAST = "last.ckpt"
UNTRAINED = "untrained"  # ckpt_path for evaluating a freshly initialised model on purpose


def run_dir(cfg: DictConfig) -> Path:
    """This run's folder: Hydra's output dir when Hydra runs the job, else <log_dir>/<experiment_name>/<run_name>."""
    try:
        out = cfg.paths.output_dir
    except Exception:  # no HydraConfig (in-process call from Python): build it from the keys
        out = None
    if not out:
        out = os.path.join(cfg.paths.log_dir, cfg.experiment_name, cfg.run_name)
    path = Path(out).expanduser().resolve()
    path.mkdir(parents=True, exist_ok=True)
    return path


def holds_only_hydra_files(folder: Path) -> bool:
    """True when ``folder`` holds nothing but Hydra's ``.hydra/`` (the composed config) and job ``*.log`` files
    (or nothing): no run has written anything of its own there yet."""
    for entry in Path(folder).iterdir():
        if entry.is_symlink():
            return False
        if not ((entry.name == ".hydra" and entry.is_dir()) or (entry.suffix == ".log" and entry.is_file())):
            return False
    return True


def _is_cwd_or_above(folder: Path) -> bool:
    """Whether ``folder`` is the working directory or one of its parents (never removed, whatever it holds)."""
    here = Path.cwd().resolve()
    return folder.resolve() in (here, *here.parents)


def remove_if_unused(folder: Path) -> bool:
    """Delete ``folder`` when it holds only Hydra's files (``holds_only_hydra_files``); a folder with a checkpoint,
    ``result.json``, ``wandb_ids.txt``, logger output or any other file is kept. Returns whether it was removed."""
    folder = Path(folder)
    if not folder.is_dir() or _is_cwd_or_above(folder) or not holds_only_hydra_files(folder):
        return False
    shutil.rmtree(folder)
    return True


def remove_failed_start(folder: Path, was_unused: bool, steps: int) -> bool:
    """Delete the folder of a fit that failed before its first optimizer step (``steps == 0``) in a folder that
    held only Hydra's files when it started (``was_unused``), with the loggers' start-up files (an empty W&B
    offline run, ``wandb_ids.txt``, CSV ``hparams.yaml``). Kept whenever a checkpoint or ``result.json`` is there,
    the folder held anything else before, or a step was trained. Returns whether it was removed."""
    folder = Path(folder)
    if not was_unused or steps != 0 or not folder.is_dir() or _is_cwd_or_above(folder):
        return False
    if (folder / "result.json").exists() or any((folder / "checkpoints").glob("*")):
        return False
    shutil.rmtree(folder)
    return True


def last_checkpoint(folder: Path) -> Path:
    return folder / "checkpoints" / LAST


def resolve_fit_ckpt(cfg: DictConfig, folder: Path) -> str | None:
    """ckpt_path for trainer.fit: an explicit file, "last" (must exist), or null = last.ckpt if ``resume``."""
    ckpt = cfg.get("ckpt_path")
    last = last_checkpoint(folder)
    if ckpt in (None, "", "null"):
        return str(last) if cfg.get("resume", True) and last.is_file() else None
    if ckpt == "last":
        if not last.is_file():
            raise FileNotFoundError(f"ckpt_path=last: {last} does not exist (run_name={cfg.run_name!r} has no "
                                    f"checkpoint yet)")
        return str(last)
    return _existing(ckpt)


def resolve_eval_ckpt(cfg: DictConfig, folder: Path) -> str | None:
    """ckpt_path for validate/test/predict: a file, "last"/"best" of the run folder, or null (untrained model)."""
    ckpt = cfg.get("ckpt_path")
    if ckpt in (None, "", "null", UNTRAINED):
        return None
    if ckpt == "last":
        return _existing(str(last_checkpoint(folder)), "ckpt_path=last")
    if ckpt == "best":
        found = sorted((folder / "checkpoints").glob("best-*.ckpt"))
        if not found:
            raise FileNotFoundError(f"ckpt_path=best: no best-*.ckpt in {folder / 'checkpoints'}")
        return str(found[-1])
    return _existing(ckpt)


def _existing(path: str, key: str = "ckpt_path") -> str:
    p = Path(path).expanduser()
    if not p.is_file():
        raise FileNotFoundError(f"{key}: checkpoint {p} does not exist")
    return str(p.resolve())


def write_result(folder: Path, result: dict[str, Any]) -> Path:
    """``<folder>/result.json`` (atomic)."""
    path = folder / "result.json"
    write_text_atomic(path, json.dumps(result, indent=1, sort_keys=True, default=str))
    return path
