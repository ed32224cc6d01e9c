"""Settings of the GU's correction on a loop closure, and of the learned corrector's training.

* ``CorrectionSettings``: the ESMN's (``runtime.corrections``): which correction (the registry's names: none,
  3dcnn = the paper's learned 3D-CNN, register = view registration, posegraph), its keyword arguments, and the
  schedule of the learned one (history snapshots, the memory window it sees, the gap between two corrections);
  ``POSE_GRAPH_BACKENDS``: the pose graph's solvers (``corrector_kwargs.backend``, default ``POSE_GRAPH_BACKEND``);
* ``CorrectorNetSettings``: the MapCorrector's architecture (the ESMN's ``corrector_kwargs`` for 3dcnn);
* ``CorrectorTraining``: what ``CorrectorSystem`` adds (the synthetic loop closures it trains on);
  ``CorrectorSystemSettings``: all of the CorrectorSystem's (its learning rate 1e-3);
  ``CORRECTOR_CHECKPOINT_KEYS``: ESMN key <- CorrectorSystem hyperparameter of the same meaning.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

from esm_lit.settings._base import Settings, compose, setting
from esm_lit.settings.bvu import BVUSettings
from esm_lit.settings.loop_closure import AUTHORS_RADIUS_M, AUTHORS_RECENT_WINDOW
from esm_lit.settings.optim import OptimSettings

#: the corrections ``runtime.corrections`` registers, by name
CORRECTION_NAMES: tuple[str, ...] = ("none", "3dcnn", "register", "posegraph")
#: the pose graph's solvers (``corrector_kwargs.backend`` of ``corrector: posegraph``; models/pose_graph.py): GTSAM
#: (iSAM2 online, Levenberg-Marquardt for the final solve), or the hand-written Gauss-Newton kept as its test oracle
POSE_GRAPH_BACKENDS: tuple[str, ...] = ("gtsam", "reference")
POSE_GRAPH_BACKEND: str = "gtsam"


@dataclass
class CorrectionSettings(Settings):
    corrector: str = setting("none", follows=True)   # none | 3dcnn (paper) | register | posegraph
    corrector_kwargs: Optional[dict[str, Any]] = setting(None, follows=True)  # 3dcnn: width/depth; register:
    #                                       ViewRegistration's; posegraph: ViewRegistration's and PoseGraph's by name
    #                                       (its ``backend``: POSE_GRAPH_BACKENDS, default POSE_GRAPH_BACKEND)
    history: int = setting(4, at_eval=True)            # 3dcnn: past global maps the corrector sees
    history_every: int = setting(16, at_eval=True)     # 3dcnn: steps between two of them
    correct_size: Optional[int] = setting(64, at_eval=True)  # 3dcnn: memory window (cells) it sees (None = all)
    correct_gap: int = setting(80, at_eval=True)       # minimum steps between two corrections

    def _check(self, prefix: str) -> None:
        if self.correct_gap < 0:
            raise ValueError(f"correct_gap={self.correct_gap} must be >= 0 steps")
        if self.corrector is not None and self.corrector not in CORRECTION_NAMES:
            raise ValueError(f"{prefix}corrector={self.corrector!r}: choose one of {list(CORRECTION_NAMES)}")
        backend = (self.corrector_kwargs or {}).get("backend", POSE_GRAPH_BACKEND)
        if self.corrector == "posegraph" and backend not in POSE_GRAPH_BACKENDS:
            raise ValueError(f"{prefix}corrector_kwargs.backend={backend!r}: choose one of {list(POSE_GRAPH_BACKENDS)}")


@dataclass
class CorrectorNetSettings(Settings):
    width: int = setting(16)    # channels of the first 3D convolution
    depth: int = setting(3)     # 3D convolution blocks


@dataclass
class CorrectorTraining(Settings):
    """CorrectorSystem's sample making (systems/corrector.py): the BVU's local grid, the memory window and history
    (the ESMN's ``correct_size`` / ``history`` / ``history_every`` of a model that loads it), the egomotion noise
    and the loop-closure masks on the true poses."""

    map_size: int = setting(BVUSettings.map_size)
    map_extent: float = setting(BVUSettings.map_extent)
    global_size: int = setting(CorrectionSettings.correct_size)
    history: int = setting(CorrectionSettings.history)
    history_every: int = setting(CorrectionSettings.history_every)
    noise: float = setting(0.15)                   # multiplicative egomotion noise of the "noisy" memory
    samples_per_episode: int = setting(4)
    radius_m: float = setting(AUTHORS_RADIUS_M)
    recent_window: int = setting(AUTHORS_RECENT_WINDOW)
    rotate: bool = setting(True)                   # a random rotation of every sample's maps
    scale_range: tuple[float, float] = setting((0.9, 1.1))
    seed: int = setting(0)


#: ESMN key <- CorrectorSystem hyperparameter (map_size / map_extent must equal the BVU's)
CORRECTOR_CHECKPOINT_KEYS: dict[str, str] = {"correct_size": "global_size", "history": "history",
                                             "history_every": "history_every", "map_size": "map_size",
                                             "map_extent": "map_extent"}

CorrectorSystemSettings = compose("CorrectorSystemSettings", {"net": CorrectorNetSettings,
                                                              "training": CorrectorTraining, "optim": OptimSettings},
                                  module=__name__, defaults={"lr": 1e-3}, doc="CorrectorSystem's settings.")
