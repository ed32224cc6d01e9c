"""Building an ESMN's parts and its step loop from its settings (``settings.ESMNSettings``: an ESMNSystem's
hyperparameters, an ESMN checkpoint's, ESMNStream's; a dict of its keys, the missing ones at their defaults): the
sub-networks (``build_parts``), the GU memory (``build_memory``) and the ``ESMNCore`` around them with its detector
and correction (``build_core``, the correction from ``corrections.build_correction``)."""
from __future__ import annotations

from typing import Any, Mapping

from torch import nn

from esm_lit.models import build_place_net
from esm_lit.models.bvu_factory import build_bvu
from esm_lit.models.corrector import MapCorrector
from esm_lit.models.grid_memory import EgocentricMemory, ExpandableMemory, WorldMemory
from esm_lit.runtime.core import ESMNCore
from esm_lit.runtime.corrections import build_correction
from esm_lit.runtime.loop_closure import LoopClosureDetector
from esm_lit.runtime.sequence_matching import SequenceSpec
from esm_lit.settings import RUNTIME_KEYS, ESMNSettings

MEMORIES = {"egocentric": EgocentricMemory, "world": WorldMemory, "expandable": ExpandableMemory}


def build_memory(kind: str, size: int, cell: float, emb_dim: int, store_embeddings: bool, device=None,
                 start_pose=(0.0, 0.0, 0.0), origin=None, map_channels: int = 1):
    """A GridMemory: ``kind`` in MEMORIES, ``size`` x ``size`` cells of ``cell`` metres, ``map_channels`` map
    channels plus ``emb_dim`` embedding channels when ``store_embeddings``. World-frame kinds start at
    ``start_pose``."""
    if kind not in MEMORIES:
        raise ValueError(f"memory={kind!r}: choose one of {sorted(MEMORIES)}")
    emb = emb_dim if store_embeddings else 0
    kw: dict[str, Any] = dict(channels=map_channels + emb, height=size, width=size, cell=cell,
                              map_channels=map_channels,
                              emb_channels=emb, device=device)
    if kind != "egocentric":
        kw.update(start_pose=start_pose, origin=origin)
    return MEMORIES[kind](**kw)


#: state-dict prefix of each part inside an ESMNSystem checkpoint
PARTS_PREFIXES: dict[str, str] = {"bvu": "bvu.", "place_net": "place_net.", "corrector": "corrector."}

#: the runtime settings and their defaults (``settings.ESMNSettings``' runtime groups; read-only view)
ESMN_DEFAULTS: dict[str, Any] = {k: v for k, v in ESMNSettings().asdict().items() if k in RUNTIME_KEYS}


def esmn_settings(h: Mapping[str, Any] | Any) -> Any:
    """``h`` as ESMNSettings: an instance as it is, a dict of its keys (the missing ones at their defaults);
    UnknownSetting for a key it does not have, ValueError naming ``model.<key>`` for a bad value."""
    if isinstance(h, ESMNSettings):
        return h
    return ESMNSettings.from_dict(dict(h), unset=True)


def build_parts(h: Mapping[str, Any] | Any) -> dict[str, nn.Module | None]:
    """{"bvu", "place_net", "corrector"} nn.Modules from settings ``h`` (``esmn_settings``)."""
    s = esmn_settings(h)
    bvu = build_bvu(s.part("bvu"))
    place_net = None
    if s.place_net not in (None, "none"):
        try:
            place_net = build_place_net(s.place_net, image_size=s.image_size, dim=s.pu_dim, **(s.pu_kwargs or {}))
        except ValueError as e:
            raise ValueError(f"place_net={s.place_net!r}: {e}") from None
    corrector = MapCorrector(**(s.corrector_kwargs or {})) if s.corrector == "3dcnn" else None
    return {"bvu": bvu, "place_net": place_net, "corrector": corrector}


def build_core(parts: dict[str, nn.Module | None], h: Mapping[str, Any] | Any, device=None) -> ESMNCore:
    """An ESMNCore around ``parts`` with the memory, detector and correction of settings ``h``. A MapCorrector in
    ``parts["corrector"]`` is the learned correction ("3dcnn") also when ``h`` names none."""
    s = esmn_settings(h)
    k = parts["bvu"].state_channels if s.state_from_memory else 1
    mem = build_memory(s.memory, s.memory_size, s.map_extent / s.map_size, s.pu_dim,
                       s.store_embeddings and parts["place_net"] is not None, device=device, map_channels=k)
    det = None
    if s.loop_closure and parts["place_net"] is not None:
        seq = SequenceSpec.from_keys(s.sequence_length, s.sequence_step_m, s.sequence_turn_m)
        det = LoopClosureDetector(lambda q, m: m[:, 0], radius_m=s.radius_m, recent_window=s.recent_window,
                                  alpha=s.alpha, sequence=seq, place_cap=s.place_cap)
    module, c = parts.get("corrector"), s.part("correction")
    if module is not None and c.corrector in (None, "none"):
        c = c.replace(corrector="3dcnn")  # a MapCorrector among the parts corrects (the paper's learned correction)
    elif module is not None and c.corrector != "3dcnn":
        raise ValueError(f"corrector={c.corrector!r}: the 3D-CNN corrector among the parts and {c.corrector!r} "
                         f"exclude each other")
    correction = build_correction(c, module, s.map_extent)
    return ESMNCore(parts["bvu"], parts["place_net"], mem, det, correction, s.distance, s.store_embeddings,
                    s.state_from_memory, s.write_window)
