"""esm_lit.runtime.corrections: what the ESMN's GU does on a loop closure, one module per correction behind one
protocol (``base.Correction``: bind / reset / observe / correct, its schedule with it) and a registry by name
(``registry.CORRECTIONS``, ``build_correction``): ``none``, ``3dcnn`` (the paper's learned MapCorrector,
``learned``), ``register`` (view registration, ``register``), ``posegraph`` (a pose graph with registered loop
edges and the memory redrawn, ``posegraph``)."""
from esm_lit.runtime.corrections.base import Correction, StepData
from esm_lit.runtime.corrections.learned import LearnedCorrection
from esm_lit.runtime.corrections.none import NoCorrection
from esm_lit.runtime.corrections.posegraph import PoseGraphCorrection
from esm_lit.runtime.corrections.register import RegistrationCorrection
from esm_lit.runtime.corrections.registry import CORRECTIONS, build_correction

__all__ = ["Correction", "StepData", "LearnedCorrection", "NoCorrection", "PoseGraphCorrection",
           "RegistrationCorrection", "CORRECTIONS", "build_correction"]
