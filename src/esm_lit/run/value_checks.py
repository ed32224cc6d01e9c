"""Value checks of a composed train.yaml / eval.yaml config, run before any data is read or a model is built; each
problem a ValueError of one line naming the key. The schemas (``config.schema``) check keys and types; these check
ranges, and the values of the Lightning groups, which the schemas pass through unchecked.

* a required key left ``???`` (``data=authors`` without ``data.root``);
* data: ``batch_size`` >= 1, ``num_workers`` >= 0, ``window`` >= 1, ``image_size`` >= 1 (the DataModules check
  the same when built from Python);
* model: ``lr`` a finite number > 0; ``tbptt_k`` >= 1 step (null, where the schema allows it: the whole window in
  one chunk); ``map_size`` equal to the dataset's local-map size N (``check_map_size``) for the systems that train
  on or score against the dataset's local maps (:data:`DATA_MAP_SYSTEMS`);
* trainer: a value of the type ``lightning.pytorch.Trainer``'s signature names for the key, where that is a plain
  type (``trainer.max_epochs=abc``);
* ``optimized_metric`` / ``sweep_metrics``: names (strings). Whether a step logs them is known once a validation
  has run: ``callbacks.LoggedMetricCheck`` checks them then.
"""
from __future__ import annotations

import inspect
import json
import math
import numbers
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union

from omegaconf import DictConfig, ListConfig, OmegaConf

from esm_lit.episodes import EpisodeError, episode_dirs, read_manifest

#: systems whose ``map_size`` must equal the dataset's local-map size N (they train on, or build their samples
#: from, the batches' (B,T,N,N) ``local_map``/``accum_map`` with cells of ``map_extent / map_size`` metres)
DATA_MAP_SYSTEMS: frozenset[str] = frozenset({
    "esm_lit.systems.bvu.BVUPerFrameSystem",
    "esm_lit.systems.bvu.BVURecurrentSystem",
    "esm_lit.systems.corrector.CorrectorSystem",
})

#: data keys -> smallest accepted value
DATA_MINIMUM: dict[str, int] = {"batch_size": 1, "num_workers": 0, "window": 1, "image_size": 1}

#: the data keys that name the splits a DataModule serves
SPLIT_KEYS: tuple[str, ...] = ("train_split", "val_split", "test_split", "predict_split", "split")

_UNRESOLVED = object()


def _value(node: DictConfig, key: str) -> Any:
    """``node[key]`` resolved, or _UNRESOLVED when it cannot be resolved here (left to whoever reads it)."""
    try:
        return node[key]
    except Exception:
        return _UNRESOLVED


def _is_int(v: Any) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def missing_keys(cfg: DictConfig) -> list[str]:
    """Dotted keys of ``cfg`` left ``???`` (read unresolved: interpolations are not followed)."""
    out: list[str] = []

    def walk(node: Any, path: str) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{path}.{k}" if path else str(k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, f"{path}[{i}]")
        elif node == "???":
            out.append(path)
    walk(OmegaConf.to_container(cfg, resolve=False), "")
    return out


# --------------------------------------------------------------------------------------------------------- data
def check_data(data: DictConfig) -> None:
    """:data:`DATA_MINIMUM` on the keys ``data`` has (each an integer)."""
    for key, low in DATA_MINIMUM.items():
        if key not in data:
            continue
        v = _value(data, key)
        if v is _UNRESOLVED:
            continue
        if not _is_int(v) or v < low:
            raise ValueError(f"data.{key}={v!r}: must be an integer >= {low}")


def data_map_size(data: DictConfig) -> tuple[int, str] | None:
    """The local-map size N of the data ``data`` serves and where it comes from: ``data.map_size`` for a converted
    real-data source (authors, 2D3DS), else the ``local_map`` shape in the meta.json of the first episode of each
    split the config names (no array is read). None when it cannot be told yet (no dataset there: the DataModule
    names that problem when it reads the data)."""
    if "map_size" in data:
        v = _value(data, "map_size")
        return (int(v), "data.map_size") if _is_int(v) else None
    root = _value(data, "root") if "root" in data else None
    if not isinstance(root, str) or root in ("", "???"):
        return None
    root_path = Path(root).expanduser()
    try:
        read_manifest(root_path)
    except EpisodeError:
        return None
    for key in SPLIT_KEYS:
        split = _value(data, key) if key in data else None
        if not isinstance(split, str):
            continue
        try:
            folders = episode_dirs(root_path, split)
        except EpisodeError:
            continue
        for folder in folders[:1]:
            try:
                meta = json.loads((folder / "meta.json").read_text())
                n = meta["arrays"]["local_map"]["shape"][-1]
            except (OSError, ValueError, KeyError, IndexError, TypeError):
                continue
            if _is_int(n):
                return int(n), str(folder / "meta.json")
    return None


def check_map_size(cfg: DictConfig, map_size: Any, followed: bool = False) -> None:
    """ValueError when ``map_size`` (the model's) is not the dataset's local-map size, for a model in
    :data:`DATA_MAP_SYSTEMS`; nothing when either is not known (None: it follows a checkpoint). ``followed``: the
    value is the built model's, ``model.map_size`` being unset (a checkpoint's or the built-in default)."""
    model, data = cfg.get("model"), cfg.get("data")
    if model is None or data is None or _value(model, "_target_") not in DATA_MAP_SYSTEMS or not _is_int(map_size):
        return
    found = data_map_size(data)
    if found is None or found[0] == map_size:
        return
    n, where = found
    given = "model.map_size" + ("=null follows its checkpoint or the built-in default, " if followed else "=")
    raise ValueError(f"{given}{map_size}, but the data's local maps have {n} x {n} cells ({where}): set "
                     f"model.map_size={n}, or use a dataset generated with {map_size}-cell maps")


# -------------------------------------------------------------------------------------------------------- model
def check_model(model: DictConfig) -> None:
    """``lr`` a finite number > 0; ``tbptt_k`` an integer >= 1 (or null where the schema allows it)."""
    if "lr" in model:
        v = _value(model, "lr")
        if v is not _UNRESOLVED and v is not None and not (
                isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise ValueError(f"model.lr={v!r}: the learning rate must be a finite number > 0")
    if "tbptt_k" in model:
        v = _value(model, "tbptt_k")
        if v is not _UNRESOLVED and v is not None and not (_is_int(v) and v >= 1):
            nullable = model._get_node("tbptt_k")._is_optional()
            hint = "; null: the whole window in one chunk" if nullable else ""
            raise ValueError(f"model.tbptt_k={v!r}: the truncated-BPTT chunk must be an integer >= 1 step (a value "
                             f">= the window is one chunk{hint})")


# ------------------------------------------------------------------------------------------------------ trainer
def _members(tp: Any) -> tuple[Any, ...]:
    if typing.get_origin(tp) in (Union, types.UnionType):
        return typing.get_args(tp)
    return (tp,)


def _plain_types(tp: Any) -> str:
    """``tp`` in words: "int or null", "64 or 32 or '32-true' ..."."""
    names: list[str] = []
    for a in _members(tp):
        if typing.get_origin(a) is Literal:
            names += [repr(x) for x in typing.get_args(a)]
        elif a is type(None):
            names.append("null")
        else:
            names.append(getattr(a, "__name__", str(a)))
    return " or ".join(dict.fromkeys(names))


def accepts(value: Any, tp: Any) -> bool | None:
    """Whether ``value`` is a ``tp`` (True/False) for a type made of int, float, bool, str, None and Literal; None
    when ``tp`` holds another type (a class, a list type) that the value might be."""
    results = []
    for a in _members(tp):
        if typing.get_origin(a) is Literal:
            results.append(any(value == x and type(value) is type(x) for x in typing.get_args(a)))
        elif a is type(None):
            results.append(value is None)
        elif a is bool:
            results.append(isinstance(value, bool))
        elif a is int:
            results.append(_is_int(value))
        elif a is float:
            results.append(isinstance(value, numbers.Real) and not isinstance(value, bool))
        elif a is str:
            results.append(isinstance(value, str))
        else:
            results.append(None)
    if any(r is True for r in results):
        return True
    return None if any(r is None for r in results) else False


def trainer_types() -> dict[str, Any]:
    """Keyword -> annotated type of ``lightning.pytorch.Trainer.__init__``."""
    from lightning.pytorch import Trainer  # lazy: the CLI imports this module before it needs Lightning
    hints = typing.get_type_hints(Trainer.__init__)
    return {k: hints[k] for k in inspect.signature(Trainer.__init__).parameters if k in hints}


def check_trainer(trainer: DictConfig) -> None:
    """A ValueError naming ``trainer.<key>`` for a value that is not of the type the Trainer takes there, where
    that type is plain (int, float, bool, str, a Literal, null); other keys are Lightning's to check."""
    target = _value(trainer, "_target_") if "_target_" in trainer else None
    if target != "lightning.pytorch.Trainer":
        return
    hints = trainer_types()
    for key in trainer:
        if str(key).startswith("_") or key not in hints:
            continue
        v = _value(trainer, key)
        if v is _UNRESOLVED:
            continue
        if isinstance(v, (DictConfig, ListConfig)):
            try:
                v = OmegaConf.to_container(v, resolve=True)
            except Exception:  # an interpolation that resolves only inside the Hydra job
                continue
        if accepts(v, hints[key]) is False:
            raise ValueError(f"trainer.{key}={v!r}: must be {_plain_types(hints[key])} (lightning.pytorch.Trainer's "
                             f"{key})")


# ------------------------------------------------------------------------------------------------------ metrics
def check_metric_names(cfg: DictConfig) -> None:
    """``optimized_metric`` a non-empty string or null, ``sweep_metrics`` a list of them or null."""
    v = cfg.get("optimized_metric")
    if v is not None and (not isinstance(v, str) or not v.strip()):
        raise ValueError(f"optimized_metric={v!r}: give a logged metric name such as val/loss, or null")
    names = cfg.get("sweep_metrics")
    for i, n in enumerate(names or []):
        if not isinstance(n, str) or not n.strip():
            raise ValueError(f"sweep_metrics[{i}]={n!r}: give a logged metric name such as val/loss")


def check_values(cfg: DictConfig) -> None:
    """Every check of the module docstring on a composed train.yaml / eval.yaml config; ValueError naming the
    first bad key."""
    missing = missing_keys(cfg)
    if missing:
        what = "PATH" if missing[0].endswith(("root", "_dir", "_path")) else "VALUE"
        raise ValueError(f"missing required key {missing[0]!r}: give {missing[0]}={what}")
    if isinstance(cfg.get("data"), DictConfig):
        check_data(cfg.data)
    if isinstance(cfg.get("model"), DictConfig):
        check_model(cfg.model)
        if "map_size" in cfg.model:
            check_map_size(cfg, _value(cfg.model, "map_size"))
    if isinstance(cfg.get("trainer"), DictConfig):
        check_trainer(cfg.trainer)
    check_metric_names(cfg)
