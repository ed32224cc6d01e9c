"""A checkpoint's saved hyperparameters against the config a run composes.

* Resume (``esm-lit fit`` continuing from ``last.ckpt``): any model or data setting that differs from the one the
  checkpoint was trained with fails, naming every key, unless the run starts afresh (``resume=false``).
* Evaluation (``esm-lit validate|test|predict ckpt_path=...``): the model is built with the checkpoint's settings,
  so an experiment config need not repeat them; a setting given explicitly on the command line that disagrees with
  the checkpoint fails, naming the key (testing a λ = 0.5 checkpoint with ``model.lam=0.9`` would otherwise report
  0.5's numbers under 0.9's name).

Keys that name other checkpoints or files (``*_ckpt``, ``init_from``, ``*_path``) are where weights came from, not
settings: they are neither compared nor copied.
"""
from __future__ import annotations

from typing import Any, Iterable

from omegaconf import DictConfig, OmegaConf

from esm_lit.checkpoints import load_weights_only, same_setting


class SettingsMismatch(ValueError):
    """The config disagrees with the checkpoint's saved hyperparameters."""


#: settings that change how fast a run goes, not what it computes: free to change on resume
_SPEED_KEYS = frozenset({"num_workers"})


def _is_source_key(key: str) -> bool:
    return key.endswith("_ckpt") or key == "init_from" or key.endswith("_path") or key in _SPEED_KEYS


def differences(saved: dict[str, Any], current: dict[str, Any]) -> list[tuple[str, Any, Any]]:
    """(key, saved value, current value) for every setting present in both that differs."""
    out = []
    for k in sorted(set(saved) & set(current)):
        if _is_source_key(k):
            continue
        if not same_setting(saved[k], current[k]):
            out.append((k, saved[k], current[k]))
    return out


def _fmt(diffs: Iterable[tuple[str, Any, Any]], prefix: str) -> str:
    return "; ".join(f"{prefix}{k}={cur!r} but the checkpoint has {k}={old!r}" for k, old, cur in diffs)


def check_resume(ckpt_path: str, checkpoint: dict[str, Any], model_hparams: dict[str, Any],
                 data_hparams: dict[str, Any] | None = None) -> None:
    """Raise SettingsMismatch naming every model/data setting that differs from the checkpoint's."""
    diffs = [("model.", d) for d in differences(checkpoint.get("hyper_parameters") or {}, model_hparams)]
    if data_hparams is not None:
        diffs += [("data.", d) for d in differences(checkpoint.get("datamodule_hyper_parameters") or {},
                                                     data_hparams)]
    if diffs:
        text = "; ".join(_fmt([d], p) for p, d in diffs)
        raise SettingsMismatch(f"cannot resume from {ckpt_path}: {text}. Run with the checkpoint's settings, or "
                               f"start afresh with resume=false (or another run_name)")


def task_overrides() -> list[str] | None:
    """This job's command-line overrides (Hydra's task overrides); None outside Hydra (an in-process call)."""
    try:
        from hydra.core.hydra_config import HydraConfig
        return list(HydraConfig.get().overrides.task)
    except ValueError:
        return None


def explicit_model_keys(task_overrides: Iterable[str]) -> set[str]:
    """Model keys set on the command line (``model.lam=0.9``, ``+model.x=1``), from Hydra's task overrides."""
    keys = set()
    for o in task_overrides:
        key = o.split("=", 1)[0].lstrip("+~")
        if key.startswith("model."):
            keys.add(key.split(".")[1])
    return keys


def model_node_for_checkpoint(node: DictConfig, ckpt_path: str, checkpoint: dict[str, Any], accepted: set[str],
                              explicit: set[str], eval_settings: Iterable[str] = ()) -> DictConfig:
    """``node`` with the checkpoint's saved settings for every key the class accepts and the user did not set;
    SettingsMismatch when an explicit one disagrees, except for ``eval_settings`` (the class's ``EVAL_SETTINGS``:
    inference-time settings such as loop-closure masks, which an explicit override may change)."""
    saved = {k: v for k, v in (checkpoint.get("hyper_parameters") or {}).items()
             if k in accepted and not _is_source_key(k)}
    current = OmegaConf.to_container(node, resolve=True)
    free = set(eval_settings)
    clashes = [d for d in differences(saved, current) if d[0] in explicit and d[0] not in free]
    if clashes:
        raise SettingsMismatch(f"{_fmt(clashes, 'model.')} ({ckpt_path}): drop the override to use the "
                               f"checkpoint's value")
    follow = {k: v for k, v in saved.items() if k not in explicit}
    merged = OmegaConf.create(OmegaConf.to_container(node, resolve=True))
    return OmegaConf.merge(merged, OmegaConf.create(_containers(follow)))


def _containers(d: dict[str, Any]) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


#: model keys naming the checkpoint a training stage starts from (its image size is the stage's)
_SOURCE_KEYS = ("init_from", "bvu_ckpt", "pu_ckpt")


def set_on_command_line(key: str, overrides: Iterable[str] | None) -> bool:
    """Whether ``key`` (e.g. ``data.image_size``) was given on the command line (None: unknown, counts as set)."""
    return overrides is None or any(o.split("=", 1)[0].lstrip("+~") == key for o in overrides)


def data_image_size_follows(cfg: DictConfig, image_size: Any, overrides: Iterable[str] | None) -> None:
    """``data.image_size`` := ``image_size`` (a checkpoint's) unless it was set on the command line."""
    if image_size is not None and "image_size" in cfg.get("data", {}) and \
            not set_on_command_line("data.image_size", overrides):
        cfg.data.image_size = int(image_size)


def source_image_size(model: DictConfig) -> int | None:
    """The image size of the checkpoint a training stage starts from (``model.init_from``/``bvu_ckpt``/``pu_ckpt``),
    read weights-only; None without one."""
    for key in _SOURCE_KEYS:
        path = model.get(key)
        if path:
            h = load_weights_only(path).get("hyper_parameters") or {}
            if h.get("image_size") is not None:
                return int(h["image_size"])
    return None
