"""The Place Unit's settings (paper Sec. III-D): the place net h(I_t) and the distance D of eq. 3.

One definition for ``PlaceUnitSystem`` (keys ``dim``, ``net_kwargs``) and the place unit of the ESMN, whose flat
keys rename two of them (``ESMN_NAMES``: ``model.pu_dim``, ``model.pu_kwargs``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from esm_lit.settings._base import Settings, compose, setting
from esm_lit.settings.optim import OptimSettings


@dataclass
class PlaceUnitSettings(Settings):
    place_net: str = setting("small", follows=True)    # paper | authors | small (models/pu.py PLACE_NETS); none
    image_size: int = setting(64, follows=True)        # side S of the frames, pixels
    dim: int = setting(128, follows=True)              # h(I_t) dimension D
    distance: str = setting("mse", follows=True)       # D of eq. 3: mse (paper) | l1 (authors)
    net_kwargs: Optional[dict[str, Any]] = setting(None, follows=True)  # widths etc. of the place net


#: PlaceUnitSettings field -> the ESMN's flat key where it differs
ESMN_NAMES: dict[str, str] = {"dim": "pu_dim", "net_kwargs": "pu_kwargs"}


@dataclass
class PlaceUnitTraining(Settings):
    """What only the PlaceUnitSystem has."""

    figures: bool = setting(True)   # validation distance histograms, example triplets, per-triplet table


PlaceUnitSystemSettings = compose("PlaceUnitSystemSettings", {"place_unit": PlaceUnitSettings,
                                                              "optim": OptimSettings, "training": PlaceUnitTraining},
                                  module=__name__, doc="PlaceUnitSystem's settings.")
