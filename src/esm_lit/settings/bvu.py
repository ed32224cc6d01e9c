"""The BVU's settings (paper Sec. III-C): the per-frame mapper g, the merge U of eq. 1 and the local map's grid.

One definition for ``BVUPerFrameSystem`` / ``BVURecurrentSystem`` (their ``model.<key>``: ``BVUPerFrameSettings``,
``BVURecurrentSettings``), the BVU part of the ESMN (the same flat keys), ``models.bvu_factory.build_bvu`` and a
BVU checkpoint's saved hyperparameters.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from esm_lit.settings._base import Settings, compose, setting
from esm_lit.settings.optim import OptimSettings


@dataclass
class BVUSettings(Settings):
    mapper: str = setting("small", follows=True)       # paper | authors | small | biclassi | chance
    merge: str = setting("gated", follows=True)        # gated (confidence-weighted) | tanh (paper eq. 2) | clamp
    lam: Optional[float] = setting(None)               # the merge's lambda (tanh, gated); None = its default 0.5
    image_size: int = setting(64, follows=True)        # side S of the frames, pixels
    map_size: int = setting(32, follows=True)          # N cells of the local map
    map_extent: float = setting(7.68, follows=True)    # metres spanned by the local map
    state_upsample: int = setting(1, follows=True)     # the recurrent state at N * state_upsample cells
    mapper_kwargs: Optional[dict[str, Any]] = setting(None, follows=True)  # widths etc. of the mapper
    merge_kwargs: Optional[dict[str, Any]] = setting(None, follows=True)   # e.g. value_activation, learn_lam

    def _check(self, prefix: str) -> None:
        for key in ("image_size", "map_size", "state_upsample"):
            v = getattr(self, key)
            if v is not None and v < 1:
                raise ValueError(f"{prefix}{key}={v} must be >= 1")
        if self.map_extent is not None and not 0 < self.map_extent < float("inf"):
            raise ValueError(f"{prefix}map_extent={self.map_extent} must be a finite number > 0 metres")

    @property
    def cell(self) -> float:
        """Metres per local-map cell."""
        return self.map_extent / self.map_size


#: the BVU architecture (the keys that follow a BVU checkpoint; ``lam`` is a setting of the merge, not a weight)
BVU_ARCH_KEYS: tuple[str, ...] = BVUSettings.follow_keys()


@dataclass
class BVURecurrentTraining(Settings):
    """What only the recurrent BVU system has: truncated BPTT, teacher forcing, the checkpoint it starts from."""

    tbptt_k: Optional[int] = setting(8)              # truncated-BPTT chunk, steps (None = the whole window; >= 1)
    grad_clip: float = setting(1.0)                  # max gradient norm (0: off)
    teacher_forcing: bool = setting(False)           # the authors' m20: GT accumulated map as the previous state
    init_from: Optional[str] = setting(None)         # a checkpoint (e.g. a per-frame BVU's) to start from
    init_prefix: str = setting("bvu.mapper.")        # its state-dict entries loaded ...
    bvu_init_target: str = setting("mapper")         # ... into the mapper or the whole bvu


BVUPerFrameSettings = compose("BVUPerFrameSettings", {"bvu": BVUSettings, "optim": OptimSettings},
                              module=__name__, doc="BVUPerFrameSystem's settings: the BVU and the optimiser.")
#: the recurrent system's architecture follows ``init_from`` (image_size is checked against it instead); without
#: one its built-in architecture is this definition's defaults, the paper's mapper
BVURecurrentSettings = compose("BVURecurrentSettings", {"bvu": BVUSettings, "optim": OptimSettings,
                                                        "training": BVURecurrentTraining},
                               module=__name__, defaults={"mapper": "paper"},
                               doc="BVURecurrentSystem's settings: the BVU, the optimiser, its training.")
#: the recurrent system's keys that follow ``init_from`` when left unset (None)
RECURRENT_ARCH_KEYS: tuple[str, ...] = tuple(k for k in BVU_ARCH_KEYS if k != "image_size")
