"""Rebuilding nn.Modules from the checkpoints the systems write: one function per kind of checkpoint.

Every file is read once, with ``torch.load(weights_only=True)`` (``safe_load.load_weights_only``), and every
part is loaded by state-dict prefix with strict key checks (``weights.load_prefixed``). Errors name the file.

* ``bvu_from_checkpoint``: the BVU of a ``BVUPerFrameSystem`` / ``BVURecurrentSystem`` checkpoint
  (``bvu_and_settings_from_checkpoint``: with the settings it was built with);
* ``place_net_from_checkpoint``: the place net (and its distance) of a ``PlaceUnitSystem`` checkpoint;
* ``corrector_from_checkpoint``: the ``MapCorrector`` of a ``CorrectorSystem`` checkpoint;
* ``esmn_parts_from_checkpoint``: the parts and settings of an ``ESMNSystem`` checkpoint;
* ``system_from_checkpoint``: any LightningModule class rebuilt from its saved hyperparameters and weights.
"""
from __future__ import annotations

import os
from typing import Any

from torch import nn

from esm_lit.checkpoints.weights import load_prefixed, read_checkpoint, read_hparams
from esm_lit.models import BVU, MapCorrector, build_place_net
from esm_lit.models.bvu_factory import build_bvu
from esm_lit.runtime.parts import PARTS_PREFIXES, build_parts
from esm_lit.settings import RUNTIME_KEYS, BVUSettings, CorrectorNetSettings, PlaceUnitSettings

#: hyperparameters of a BVU system checkpoint that build_bvu takes (``settings.BVUSettings``)
BVU_KEYS = BVUSettings.keys()


def bvu_and_settings_from_checkpoint(path: str | os.PathLike, ckpt: dict | None = None,
                                     **overrides: Any) -> tuple[BVU, dict[str, Any]]:
    """(the BVU of a ``BVUPerFrameSystem``/``BVURecurrentSystem`` checkpoint in eval mode, the ``BVU_KEYS`` it was
    built with). ``overrides`` change settings without weights (e.g. ``merge`` for a parameter-free merge,
    ``state_upsample``); ``ckpt``: the file's contents when already read (``read_checkpoint``)."""
    ckpt = read_checkpoint(path) if ckpt is None else ckpt
    h = read_hparams(path, "mapper", "BVU system (BVUPerFrameSystem / BVURecurrentSystem)", ckpt)
    h = {k: h[k] for k in BVU_KEYS if k in h}
    h.update(overrides)
    bvu = build_bvu(**h)
    load_prefixed(bvu, path, "bvu.", ckpt=ckpt)
    return bvu.eval(), h


def bvu_from_checkpoint(path: str | os.PathLike, ckpt: dict | None = None, **overrides: Any) -> BVU:
    """The BVU of a ``BVUPerFrameSystem``/``BVURecurrentSystem`` checkpoint, eval mode (``ckpt``, ``overrides``: as
    ``bvu_and_settings_from_checkpoint``)."""
    return bvu_and_settings_from_checkpoint(path, ckpt, **overrides)[0]


def place_net_from_checkpoint(path: str | os.PathLike) -> tuple[nn.Module, dict[str, Any]]:
    """(place net in eval mode, its settings {place_net, image_size, dim, distance, net_kwargs}) of a
    ``PlaceUnitSystem`` checkpoint."""
    ckpt = read_checkpoint(path)
    h = read_hparams(path, "place_net", "PlaceUnitSystem", ckpt)
    net = build_place_net(h["place_net"], image_size=h["image_size"], dim=h["dim"], **(h.get("net_kwargs") or {}))
    load_prefixed(net, path, "net.", ckpt=ckpt)
    return net.eval(), {k: h.get(k) for k in PlaceUnitSettings.keys()}


def corrector_from_checkpoint(path: str | os.PathLike) -> MapCorrector:
    """The 3D-CNN ``MapCorrector`` of a ``CorrectorSystem`` checkpoint, eval mode."""
    ckpt = read_checkpoint(path)
    h = read_hparams(path, "global_size", "CorrectorSystem", ckpt)
    corrector = MapCorrector(**{k: h[k] for k in CorrectorNetSettings.keys()})
    load_prefixed(corrector, path, "corrector.", ckpt=ckpt)
    return corrector.eval()


def esmn_parts_from_checkpoint(path: str | os.PathLike, **overrides: Any
                               ) -> tuple[dict[str, nn.Module | None], dict[str, Any]]:
    """The parts {"bvu", "place_net", "corrector"} and settings of an ``ESMNSystem`` checkpoint (every part loaded
    with strict keys). ``overrides`` change settings that hold no weights (memory kind and size, alpha, ...)."""
    ckpt = read_checkpoint(path)
    h = read_hparams(path, "memory_size", "ESMNSystem", ckpt)
    h = {k: v for k, v in h.items() if k in RUNTIME_KEYS}
    h.update(overrides)
    parts = build_parts(h)
    for name, prefix in PARTS_PREFIXES.items():
        if parts[name] is not None:
            load_prefixed(parts[name], path, prefix, ckpt=ckpt)
    return parts, h


def system_from_checkpoint(cls: type, path: str | os.PathLike, **overrides: Any):
    """``cls(**saved hyperparameters, **overrides)`` with the checkpoint's weights (strict), eval mode; a
    checkpoint of another class is a ValueError naming the file."""
    ckpt = read_checkpoint(path)
    h = {**dict(ckpt.get("hyper_parameters") or {}), **overrides}
    try:
        system = cls(**h)
    except TypeError as e:
        raise ValueError(f"{path}: not a {cls.__name__} checkpoint ({e})") from None
    if "state_dict" not in ckpt:
        raise ValueError(f"{path}: holds no state_dict")
    system.load_state_dict(ckpt["state_dict"])
    return system.eval()
