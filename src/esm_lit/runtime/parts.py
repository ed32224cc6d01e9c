"""Building an ESMN's parts and its step loop from plain settings (an ESMNSystem's hyperparameters, an ESMN
checkpoint's, ESMNStream's): the sub-networks (``build_parts``), the GU memory (``build_memory``) and the
``ESMNCore`` around them with its detector and correction (``build_core``)."""
from __future__ import annotations

import inspect
from typing import Any

import numpy as np
from torch import nn

from esm_lit.models import build_place_net
from esm_lit.models.bvu_factory import build_bvu
from esm_lit.models.corrector import MapCorrector
from esm_lit.models.grid_memory import EgocentricMemory, ExpandableMemory, WorldMemory
from esm_lit.models.pose_graph import PoseGraph
from esm_lit.models.view_registration import ViewRegistration
from esm_lit.runtime.core import ESMNCore
from esm_lit.runtime.loop_closure import LoopClosureDetector
from esm_lit.runtime.sequence_matching import SequenceSpec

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

#: settings of the composite and their defaults (ESMNSystem's __init__ keywords mirror these)
ESMN_DEFAULTS: dict[str, Any] = dict(
    mapper="small", merge="tanh", lam=0.5, image_size=64, map_size=32, map_extent=7.68, state_upsample=1,
    mapper_kwargs=None, merge_kwargs=None,
    place_net="small", pu_dim=128, pu_kwargs=None, distance="mse",
    memory="world", memory_size=500, store_embeddings=True,
    loop_closure=True, radius_m=float(np.sqrt(10.0)), recent_window=80, alpha=0.9,
    sequence_length=1, sequence_step_m=0.15, sequence_turn_m=1.0,
    corrector="none", corrector_kwargs=None, history=4, history_every=16, correct_size=64, correct_gap=80,
    state_from_memory=True, write_window=None,
)
#: correctors: "none", the paper's learned "3dcnn", "register" (ViewRegistration; corrector_kwargs go to it) or
#: "posegraph" (ViewRegistration loop edges in a PoseGraph, the memory redrawn; corrector_kwargs go to either by name)
CORRECTORS = ("none", "3dcnn", "register", "posegraph")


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


def build_parts(h: dict[str, Any]) -> dict[str, nn.Module | None]:
    """{"bvu", "place_net", "corrector"} nn.Modules from settings ``h`` (keys of ESMN_DEFAULTS)."""
    h = {**ESMN_DEFAULTS, **h}
    bvu = build_bvu(h["mapper"], h["merge"], h["image_size"], h["map_size"], h["map_extent"], h["state_upsample"],
                    h["lam"], h["mapper_kwargs"], h["merge_kwargs"])
    place_net = None
    if h["place_net"] not in (None, "none"):
        try:
            place_net = build_place_net(h["place_net"], image_size=h["image_size"], dim=h["pu_dim"],
                                        **(h["pu_kwargs"] or {}))
        except ValueError as e:
            raise ValueError(f"place_net={h['place_net']!r}: {e}") from None
    corrector = None
    if h["corrector"] == "3dcnn":
        corrector = MapCorrector(**(h["corrector_kwargs"] or {}))
    elif h["corrector"] not in (None, *CORRECTORS):
        raise ValueError(f"corrector={h['corrector']!r}: choose one of {list(CORRECTORS)}")
    return {"bvu": bvu, "place_net": place_net, "corrector": corrector}


def build_core(parts: dict[str, nn.Module | None], h: dict[str, Any], device=None) -> ESMNCore:
    """An ESMNCore around ``parts`` with the memory and detector of settings ``h``."""
    h = {**ESMN_DEFAULTS, **h}
    cell = h["map_extent"] / h["map_size"]
    k = parts["bvu"].state_channels if h["state_from_memory"] else 1
    mem = build_memory(h["memory"], h["memory_size"], cell, h["pu_dim"],
                       h["store_embeddings"] and parts["place_net"] is not None, device=device, map_channels=k)
    det = None
    if h["loop_closure"] and parts["place_net"] is not None:
        seq = SequenceSpec.from_keys(h["sequence_length"], h["sequence_step_m"], h["sequence_turn_m"])
        det = LoopClosureDetector(lambda q, m: m[:, 0], radius_m=h["radius_m"], recent_window=h["recent_window"],
                                  alpha=h["alpha"], sequence=seq)
    registration = graph = None
    if h["corrector"] == "register":
        try:
            registration = ViewRegistration(h["map_extent"], **(h["corrector_kwargs"] or {}))
        except (TypeError, ValueError) as e:
            raise ValueError(f"corrector_kwargs for corrector='register': {e}") from None
    elif h["corrector"] == "posegraph":
        try:
            reg_kw, graph_kw = _split_kwargs(h["corrector_kwargs"], ViewRegistration, PoseGraph)
            registration = ViewRegistration(h["map_extent"], **{"fraction": 1.0, **reg_kw})
            graph = PoseGraph(**graph_kw)
        except (TypeError, ValueError) as e:
            raise ValueError(f"corrector_kwargs for corrector='posegraph': {e}") from None
    return ESMNCore(parts["bvu"], parts["place_net"], mem, det, parts["corrector"], h["distance"], h["history"],
                    h["history_every"], h["store_embeddings"], h["correct_size"], h["correct_gap"],
                    h["state_from_memory"], registration, graph, h["write_window"])
