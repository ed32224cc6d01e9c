"""Build the BVU from its settings (``settings.BVUSettings``, what the BVU systems save as hyperparameters).

``build_bvu`` makes the BVU of a mapper name ("paper", "authors", "small", "biclassi", "chance") and a merge name
("tanh", "clamp", "gated"); BiClassi always integrates with ``biclassi_merge`` (union of thresholded cells).
"""
from __future__ import annotations

import inspect
from typing import Any

from esm_lit.models import MERGES, BVU, BiClassiMapper, ChanceMapper, biclassi_merge, build_mapper, build_merge
from esm_lit.settings import BVUSettings

MAPPER_NAMES = ("paper", "authors", "small", "biclassi", "chance")
#: the "small" mapper's widths, used for BiClassi too so the Fig. 5 comparison isolates the loss
SMALL_WIDTHS: dict[str, int] = {"width": 16, "hidden": 128}


def build_bvu(settings: BVUSettings | None = None, /, **keys: Any) -> BVU:
    """A BVU from its settings (``settings.BVUSettings``, or its keys: ``build_bvu(mapper="paper", ...)``, the missing
    ones at their defaults); ValueError naming the key for an unknown mapper or merge. ``lam`` None: the merge's
    default lambda; ``merge_kwargs["lam"]``, when given, wins over ``lam``."""
    if settings is not None and keys:
        raise TypeError("build_bvu takes a BVUSettings or its keys, not both")
    s = settings if settings is not None else BVUSettings.from_dict(keys, prefix="")
    mapper, merge, image_size, map_size = s.mapper, s.merge, s.image_size, s.map_size
    mk = dict(s.mapper_kwargs or {})
    if mapper == "biclassi":
        net = BiClassiMapper(image_size=image_size, map_size=map_size, **{**SMALL_WIDTHS, **mk})
        mrg = biclassi_merge(**(s.merge_kwargs or {}))
    elif mapper == "chance":
        net = ChanceMapper(map_size=map_size, **mk)
        mrg = build_merge("clamp", value_activation="relu")
    elif mapper in ("paper", "authors", "small"):
        gated = merge == "gated"
        net = build_mapper(mapper, image_size=image_size, map_size=map_size, confidence=gated, **mk)
        kw = dict(s.merge_kwargs or {})
        if merge in MERGES and "lam" in inspect.signature(MERGES[merge]).parameters:
            kw.setdefault("lam", s.lam)  # every merge that takes a lambda gets it
        try:
            mrg = build_merge(merge, **kw)
        except ValueError as e:
            raise ValueError(f"merge={merge!r}: {e}") from None
    else:
        raise ValueError(f"mapper={mapper!r}: choose one of {list(MAPPER_NAMES)}")
    return BVU(net, mrg, map_extent=s.map_extent, map_size=map_size, state_upsample=s.state_upsample)
