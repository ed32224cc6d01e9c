"""esm_lit.settings: one typed definition per component's settings (plain dataclasses, no torch, no Lightning).

Where a setting lives: ``bvu.BVUSettings`` (mapper, merge, lam, image and map grid), ``place_unit.PlaceUnitSettings``
(place net, embedding size, distance), ``loop_closure.LoopClosureSettings`` (masks, threshold, sequences, labels;
the authors' sqrt(10) m gate ``AUTHORS_RADIUS_M``), ``memory.MemorySettings`` (GU kind, size, write window),
``correction.CorrectionSettings`` (none | 3dcnn | register | posegraph and its schedule), ``optim.OptimSettings``
(Adam and schedule), ``esmn.ESMNSettings`` (all of them composed under the flat ``model.<key>`` names, plus the
part checkpoints, freezing, egomotion, TBPTT). The systems take these keys, the Hydra schemas
(``config.schema``) are derived from them, checkpoints save them as plain-typed hyperparameters.
"""
from esm_lit.settings._base import Settings, UnknownSetting, compose, setting
from esm_lit.settings.bvu import (BVU_ARCH_KEYS, RECURRENT_ARCH_KEYS, BVUPerFrameSettings, BVURecurrentSettings,
                                  BVURecurrentTraining, BVUSettings)
from esm_lit.settings.correction import (CORRECTION_NAMES, CORRECTOR_CHECKPOINT_KEYS, CorrectionSettings,
                                         CorrectorNetSettings, CorrectorSystemSettings, CorrectorTraining)
from esm_lit.settings.esmn import ESMN_FOLLOW_KEYS, RUNTIME_GROUPS, RUNTIME_KEYS, ESMNSettings, ESMNTraining
from esm_lit.settings.loop_closure import (AUTHORS_RADIUS_M, AUTHORS_RECENT_WINDOW, LABEL_RADIUS_M,
                                           LoopClosureSettings)
from esm_lit.settings.memory import MemorySettings
from esm_lit.settings.optim import OptimSettings
from esm_lit.settings.place_unit import (ESMN_NAMES as PU_ESMN_NAMES, PlaceUnitSettings, PlaceUnitSystemSettings,
                                         PlaceUnitTraining)

__all__ = ["Settings", "UnknownSetting", "compose", "setting", "BVU_ARCH_KEYS", "RECURRENT_ARCH_KEYS",
           "BVUPerFrameSettings", "BVURecurrentSettings", "BVURecurrentTraining", "BVUSettings", "CORRECTION_NAMES",
           "CORRECTOR_CHECKPOINT_KEYS", "CorrectionSettings", "CorrectorNetSettings", "CorrectorSystemSettings",
           "CorrectorTraining",
           "ESMN_FOLLOW_KEYS", "RUNTIME_GROUPS", "RUNTIME_KEYS", "ESMNSettings", "ESMNTraining", "AUTHORS_RADIUS_M",
           "AUTHORS_RECENT_WINDOW", "LABEL_RADIUS_M", "LoopClosureSettings", "MemorySettings", "OptimSettings",
           "PU_ESMN_NAMES", "PlaceUnitSettings", "PlaceUnitSystemSettings", "PlaceUnitTraining"]
