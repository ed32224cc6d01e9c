"""The corrections by name (``model.corrector``) and how each is built from the ESMN's settings
(``settings.CorrectionSettings``): ``build_correction(settings, module, map_extent)``."""
from __future__ import annotations

import inspect
from typing import Any, Callable

from torch import nn

from esm_lit.models.pose_graph import PoseGraph
from esm_lit.models.view_registration import ViewRegistration
from esm_lit.runtime.corrections.base import Correction
from esm_lit.runtime.corrections.learned import LearnedCorrection
from esm_lit.runtime.corrections.none import NoCorrection
from esm_lit.runtime.corrections.posegraph import OPTIONS as POSEGRAPH_OPTIONS, PoseGraphCorrection
from esm_lit.runtime.corrections.register import RegistrationCorrection
from esm_lit.settings import CorrectionSettings


def _split_kwargs(kwargs: dict[str, Any] | None, *targets) -> list[dict[str, Any]]:
    """Route ``kwargs`` to the constructors ``targets`` by parameter name; an unknown key raises naming it."""
    out: list[dict[str, Any]] = [{} for _ in targets]
    for key, value in (kwargs or {}).items():
        for i, cls in enumerate(targets):
            if key in inspect.signature(cls).parameters:
                out[i][key] = value
                break
        else:
            names = sorted({p for c in targets for p in inspect.signature(c).parameters} - {"extent"})
            raise ValueError(f"corrector_kwargs.{key}: unknown; choose from {names}")
    return out


def _none(s: CorrectionSettings, module: nn.Module | None, map_extent: float) -> Correction:
    return NoCorrection()


def _learned(s: CorrectionSettings, module: nn.Module | None, map_extent: float) -> Correction:
    if module is None:
        raise ValueError("corrector='3dcnn' needs the MapCorrector module (parts['corrector'])")
    return LearnedCorrection(module, s.history, s.history_every, s.correct_size, s.correct_gap)


def _register(s: CorrectionSettings, module: nn.Module | None, map_extent: float) -> Correction:
    try:
        registration = ViewRegistration(map_extent, **(s.corrector_kwargs or {}))
    except (TypeError, ValueError) as e:
        raise ValueError(f"corrector_kwargs for corrector='register': {e}") from None
    return RegistrationCorrection(registration, s.correct_gap)


def _posegraph(s: CorrectionSettings, module: nn.Module | None, map_extent: float) -> Correction:
    try:
        kw = dict(s.corrector_kwargs or {})
        own = {k: kw.pop(k) for k in POSEGRAPH_OPTIONS if k in kw}  # the redraw's (submaps or replay)
        reg_kw, graph_kw = _split_kwargs(kw, ViewRegistration, PoseGraph)
        registration = ViewRegistration(map_extent, **{"fraction": 1.0, **reg_kw})
        graph = PoseGraph(**graph_kw)
        return PoseGraphCorrection(registration, graph, s.correct_gap, **own)
    except (TypeError, ValueError) as e:
        raise ValueError(f"corrector_kwargs for corrector='posegraph': {e}") from None


#: correction name -> (its class, its builder from the settings, the module and the local map's extent in metres);
#: "3dcnn" is the paper's learned corrector, the corrector_kwargs of the others go to ViewRegistration (and
#: PoseGraph by name, its solver ``backend`` among them: settings/correction.py POSE_GRAPH_BACKENDS)
CORRECTIONS: dict[str, tuple[type[Correction], Callable[..., Correction]]] = {
    "none": (NoCorrection, _none), "3dcnn": (LearnedCorrection, _learned),
    "register": (RegistrationCorrection, _register), "posegraph": (PoseGraphCorrection, _posegraph)}


def build_correction(settings: CorrectionSettings, module: nn.Module | None, map_extent: float) -> Correction:
    """The correction ``settings.corrector`` names (None = "none"); ValueError naming the key otherwise."""
    name = settings.corrector or "none"
    if name not in CORRECTIONS:
        raise ValueError(f"corrector={name!r}: choose one of {list(CORRECTIONS)}")
    return CORRECTIONS[name][1](settings, module, map_extent)
