"""The ESMN's settings: the component definitions composed under the flat keys users, sweeps and checkpoints use
(``model.lam``, ``model.pu_dim``, ``model.radius_m``, ...), plus what only the composite has.

``ESMNSettings`` is what ``ESMNSystem`` takes and saves as hyperparameters, what its Hydra schema
(``config.schema.ESMNConfig``) and ``ESMNStream`` read, and what ``runtime.parts`` builds from (the runtime groups,
``RUNTIME_GROUPS``). A key's group: ``ESMNSettings.GROUPS``; ``settings.part("bvu")`` is the BVUSettings inside.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from esm_lit.settings._base import Settings, compose, setting
from esm_lit.settings.bvu import BVUSettings
from esm_lit.settings.correction import CorrectionSettings
from esm_lit.settings.loop_closure import LoopClosureSettings
from esm_lit.settings.memory import MemorySettings
from esm_lit.settings.optim import OptimSettings
from esm_lit.settings.place_unit import ESMN_NAMES, PlaceUnitSettings


@dataclass
class ESMNTraining(Settings):
    """What only the composite has: the part checkpoints it starts from (state-dict prefixes: "bvu." of a BVU
    system, "net." of a PlaceUnitSystem, "corrector." of a CorrectorSystem), which parts stay frozen (weights and
    BatchNorm statistics), the egomotion it is fed, truncated BPTT."""

    bvu_ckpt: Optional[str] = setting(None)
    bvu_prefix: str = setting("bvu.")
    pu_ckpt: Optional[str] = setting(None)
    pu_prefix: str = setting("net.")
    corrector_ckpt: Optional[str] = setting(None)
    corrector_prefix: str = setting("corrector.")
    freeze_bvu: bool = setting(False)
    freeze_pu: bool = setting(True)
    freeze_corrector: bool = setting(True)
    egomotion: str = setting("measured", at_eval=True)   # measured (the HDU's, noisy) | true
    tbptt_k: int = setting(32)                           # truncated-BPTT chunk, steps
    grad_clip: float = setting(1.0)                      # max gradient norm (0: off)

    def _check(self, prefix: str) -> None:
        if self.egomotion not in ("measured", "true"):
            raise ValueError(f"{prefix}egomotion={self.egomotion!r}: choose one of ['measured', 'true']")


#: the groups ``runtime.parts`` builds the parts, memory, detector and correction from
RUNTIME_GROUPS: tuple[str, ...] = ("bvu", "place_unit", "memory", "loop_closure", "correction")

ESMNSettings = compose("ESMNSettings", {
    "bvu": BVUSettings,
    "place_unit": (PlaceUnitSettings, ESMN_NAMES),
    "memory": MemorySettings,
    "loop_closure": LoopClosureSettings,
    "correction": CorrectionSettings,
    "optim": OptimSettings,
    "training": ESMNTraining,
}, module=__name__, doc="""The composite ESMN's flat settings (module docstring). Groups: bvu (BVUSettings),
place_unit (PlaceUnitSettings; dim -> pu_dim, net_kwargs -> pu_kwargs, image_size shared with the BVU), memory,
loop_closure, correction, optim, training (ESMNTraining).""")

#: the ESMN's keys that follow its part checkpoints when left unset (None; an empty kwargs dict likewise)
ESMN_FOLLOW_KEYS: tuple[str, ...] = ESMNSettings.follow_keys()
#: the runtime keys (``runtime.parts``, ``ESMNStream``)
RUNTIME_KEYS: tuple[str, ...] = ESMNSettings.group_keys(*RUNTIME_GROUPS)
