"""Reading Lightning checkpoints safely: sub-network weights by state-dict prefix, and the settings they were
trained with.

``load_prefixed(module, path, prefix)`` takes the entries of ``checkpoint["state_dict"]`` whose keys start with
``prefix`` (e.g. ``"bvu.mapper."`` from a ``BVUPerFrameSystem`` checkpoint), strips the prefix and loads them into
``module``; a missing or unexpected key raises ``KeyError`` naming the key and the file. Checkpoints are read with
``torch.load(weights_only=True)``.

Settings follow the checkpoint: one loader per kind of checkpoint (``bvu_settings``, ``pu_settings``,
``corrector_settings``, ``esmn_settings``) returns the architecture settings it was trained with, under the names
of the stage that loads it (ESMNSystem's keywords); ``resolve_settings`` fills the keys a user left at None from
them and raises ``ValueError`` naming the key when an explicitly set value disagrees.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import torch
from torch import nn

from esm_lit.checkpoints.safe_load import load_weights_only
from esm_lit.settings import (BVU_ARCH_KEYS, CORRECTOR_CHECKPOINT_KEYS, PU_ESMN_NAMES, CorrectorNetSettings,
                              PlaceUnitSettings)


def read_checkpoint(path: str | os.PathLike) -> dict:
    """The checkpoint dict at ``path``, on the CPU, through the one weights-only loader
    (``checkpoints.safe_load.load_weights_only``); errors name the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: checkpoint file not found")
    ckpt = load_weights_only(path)
    if not isinstance(ckpt, dict):
        raise ValueError(f"{path}: holds a {type(ckpt).__name__}, not a checkpoint dict")
    return ckpt


def read_state_dict(path: str | os.PathLike, ckpt: dict | None = None) -> dict[str, torch.Tensor]:
    """``state_dict`` of a Lightning checkpoint (or a bare state dict file); errors name the file. ``ckpt``: the
    file's contents when already read (``read_checkpoint``), so a file is read once."""
    ckpt = read_checkpoint(path) if ckpt is None else ckpt
    sd = ckpt.get("state_dict", ckpt)
    if not isinstance(sd, dict):
        raise ValueError(f"{path}: holds no state_dict")
    return sd


def read_hparams(path: str | os.PathLike, required: str, kind: str, ckpt: dict | None = None) -> dict[str, Any]:
    """``hyper_parameters`` of a Lightning checkpoint of ``kind`` (a system name, for errors); ``required``: a key
    every checkpoint of that kind has (ValueError naming the file when absent); ``ckpt``: as ``read_state_dict``."""
    h = (read_checkpoint(path) if ckpt is None else ckpt).get("hyper_parameters")
    if not isinstance(h, Mapping) or required not in h:
        raise ValueError(f"{path}: not a {kind} checkpoint (no {required!r} hyperparameter)")
    return dict(h)


def load_prefixed(module: nn.Module, path: str | os.PathLike, prefix: str, keep: tuple[str, ...] = (),
                  ckpt: dict | None = None) -> None:
    """Load the ``prefix``-ed entries of the checkpoint at ``path`` into ``module`` (strict key checks).

    keep: state-dict keys of ``module`` (without the prefix) that keep the value the module was built with (they
    must still exist in the file): buffers that hold settings, not weights (e.g. a fixed merge's lambda);
    ``ckpt``: as ``read_state_dict``."""
    sd = read_state_dict(path, ckpt)
    sub = {k[len(prefix):]: v for k, v in sd.items() if k.startswith(prefix)}
    if not sub:
        heads = sorted({k.split(".")[0] + "." for k in sd})
        raise KeyError(f"{path}: no state-dict keys start with {prefix!r} (prefixes there: {heads})")
    own = module.state_dict()
    missing = sorted(set(own) - set(sub))
    unexpected = sorted(set(sub) - set(own))
    if missing or unexpected:
        raise KeyError(f"{path}: loading {prefix!r} into {type(module).__name__}: missing keys "
                       f"{[prefix + k for k in missing]}, unexpected keys {[prefix + k for k in unexpected]}")
    bad = [k for k in own if own[k].shape != sub[k].shape]
    if bad:
        k = bad[0]
        raise KeyError(f"{path}: {prefix + k} has shape {tuple(sub[k].shape)}, the module expects "
                       f"{tuple(own[k].shape)}")
    for k in keep:
        sub[k] = own[k]
    module.load_state_dict(sub, strict=True)


# ------------------------------------------------------------------------------------------------------------------
# The settings a checkpoint was trained with, under ESMNSystem's names
# ------------------------------------------------------------------------------------------------------------------
#: ESMN key <- BVU system hyperparameter (BVUPerFrameSystem / BVURecurrentSystem): the BVU's architecture, the same
#: names (``settings.BVUSettings``' follow keys)
BVU_ARCH: dict[str, str] = {k: k for k in BVU_ARCH_KEYS}
#: ESMN key <- PlaceUnitSystem hyperparameter (``settings.PlaceUnitSettings``, renamed as the ESMN's keys)
PU_ARCH: dict[str, str] = {PU_ESMN_NAMES.get(k, k): k for k in PlaceUnitSettings.keys()}
#: ESMN key <- CorrectorSystem hyperparameter (map_size / map_extent must equal the BVU's)
CORRECTOR_ARCH: dict[str, str] = dict(CORRECTOR_CHECKPOINT_KEYS)


def _empty_as_none(v: Any) -> Any:
    """{} and None are the same keyword dict (Hydra's schemas default dicts to {})."""
    return None if isinstance(v, Mapping) and not v else (dict(v) if isinstance(v, Mapping) else v)


def bvu_settings(path: str | os.PathLike, ckpt: dict | None = None) -> dict[str, Any]:
    """The architecture of a BVU system checkpoint (ESMN names, ``BVU_ARCH``) plus its ``lam``; ``ckpt``: as
    ``read_state_dict``."""
    h = read_hparams(path, "mapper", "BVU system (BVUPerFrameSystem / BVURecurrentSystem)", ckpt)
    out = {k: _empty_as_none(h[src]) for k, src in BVU_ARCH.items() if src in h}
    if "lam" in h:
        out["lam"] = None if h["lam"] is None else float(h["lam"])
    return out


def pu_settings(path: str | os.PathLike, ckpt: dict | None = None) -> dict[str, Any]:
    """The architecture of a PlaceUnitSystem checkpoint (ESMN names, ``PU_ARCH``); ``ckpt``: as
    ``read_state_dict``."""
    h = read_hparams(path, "place_net", "PlaceUnitSystem", ckpt)
    return {k: _empty_as_none(h[src]) for k, src in PU_ARCH.items() if src in h}


def corrector_settings(path: str | os.PathLike, ckpt: dict | None = None) -> dict[str, Any]:
    """The architecture of a CorrectorSystem checkpoint (ESMN names): ``corrector="3dcnn"``, ``corrector_kwargs``
    (``settings.CorrectorNetSettings``: width, depth) and ``CORRECTOR_ARCH``; ``ckpt``: as ``read_state_dict``."""
    h = read_hparams(path, "global_size", "CorrectorSystem", ckpt)
    out = {k: h[src] for k, src in CORRECTOR_ARCH.items() if src in h}
    out.update(corrector="3dcnn", corrector_kwargs={k: h[k] for k in CorrectorNetSettings.keys() if k in h})
    return out


def esmn_settings(path: str | os.PathLike, ckpt: dict | None = None) -> dict[str, Any]:
    """The hyperparameters an ESMNSystem checkpoint was built with (every key, as saved); ``ckpt``: as
    ``read_state_dict``."""
    return read_hparams(path, "memory_size", "ESMNSystem", ckpt)


def same_setting(a: Any, b: Any) -> bool:
    """Whether two setting values mean the same: {} and None alike, tuples and lists alike, numbers to 1e-9
    (relative), dicts key by key."""
    a, b = _empty_as_none(a), _empty_as_none(b)
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return abs(float(a) - float(b)) <= 1e-9 * max(1.0, abs(float(a)))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_setting(x, y) for x, y in zip(a, b))
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(same_setting(a[k], b[k]) for k in a)
    return a == b


def resolve_settings(given: Mapping[str, Any], sources: list[tuple[str, Mapping[str, Any]]],
                     defaults: Mapping[str, Any], prefix: str = "model.") -> dict[str, Any]:
    """Settings for the keys of ``defaults``: the value in ``given`` when it is not None (then every checkpoint in
    ``sources`` that has the key must agree), else the checkpoints' (which must agree with each other), else the
    default.

    sources: (file name, settings) per checkpoint, e.g. ``[(bvu_ckpt, bvu_settings(bvu_ckpt))]``. Raises
    ValueError naming the key and the file, e.g. "model.merge='tanh' but bvu.ckpt was trained with merge='gated'".
    """
    out: dict[str, Any] = {}
    for key, default in defaults.items():
        have = [(name, s[key]) for name, s in sources if key in s]
        for (n1, v1), (n2, v2) in zip(have, have[1:]):
            if not same_setting(v1, v2):
                raise ValueError(f"{prefix}{key}: {n1} was trained with {key}={v1!r}, {n2} with {key}={v2!r}")
        value = given.get(key)
        if value is not None:
            for name, v in have:
                if not same_setting(value, v):
                    raise ValueError(f"{prefix}{key}={value!r} but {name} was trained with {key}={v!r} (leave "
                                     f"{prefix}{key} unset (null) to take the checkpoint's)")
            out[key] = value
        else:
            out[key] = have[0][1] if have else default
    return out
