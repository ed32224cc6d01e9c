"""Build the sub-networks from plain typed settings (what the LightningModules save as hyperparameters).

``build_bvu`` makes the BVU of a mapper name ("paper", "authors", "small", "biclassi", "chance") and a merge name
("tanh", "clamp", "gated"); BiClassi always integrates with ``biclassi_merge`` (union of thresholded cells).
"""
from __future__ import annotations

import inspect
from typing import Any

from esm_lit.models import MERGES, BVU, BiClassiMapper, ChanceMapper, biclassi_merge, build_mapper, build_merge

MAPPER_NAMES = ("paper", "authors", "small", "biclassi", "chance")
#: the "small" mapper's widths, used for BiClassi too so the Fig. 5 comparison isolates the loss
SMALL_WIDTHS: dict[str, int] = {"width": 16, "hidden": 128}


def build_bvu(mapper: str = "small", merge: str = "tanh", image_size: int = 64, map_size: int = 32,
              map_extent: float = 7.68, state_upsample: int = 1, lam: float = 0.5,
              mapper_kwargs: dict[str, Any] | None = None, merge_kwargs: dict[str, Any] | None = None) -> BVU:
    """A BVU from names and sizes; ValueError naming the key for an unknown mapper or merge."""
    mk = dict(mapper_kwargs or {})
    if mapper == "biclassi":
        net = BiClassiMapper(image_size=image_size, map_size=map_size, **{**SMALL_WIDTHS, **mk})
        mrg = biclassi_merge(**(merge_kwargs or {}))
    elif mapper == "chance":
        net = ChanceMapper(map_size=map_size, **mk)
        mrg = build_merge("clamp", value_activation="relu")
    elif mapper in ("paper", "authors", "small"):
        gated = merge == "gated"
        net = build_mapper(mapper, image_size=image_size, map_size=map_size, confidence=gated, **mk)
        kw = dict(merge_kwargs or {})
        if merge in MERGES and "lam" in inspect.signature(MERGES[merge]).parameters:
            kw.setdefault("lam", lam)  # every merge that takes a lambda gets it
        try:
            mrg = build_merge(merge, **kw)
        except ValueError as e:
            raise ValueError(f"merge={merge!r}: {e}") from None
    else:
        raise ValueError(f"mapper={mapper!r}: choose one of {list(MAPPER_NAMES)}")
    return BVU(net, mrg, map_extent=map_extent, map_size=map_size, state_upsample=state_upsample)
