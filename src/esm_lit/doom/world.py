"""Doom levels as esm_lit worlds: ``doom:<wad>[:<MAP>]`` world names, the World of a level (its walls from the
engine's sectors, level.py) and one engine session per (level, resolution) and process.

Every check runs here, before any episode: the WAD exists and is a WAD, the level is in it (wad.py), the level has
walls, and the start pose is in free space (level.py).
"""
from __future__ import annotations

import functools
import math
import re

import numpy as np

from esm_lit import geometry as geo
from esm_lit.doom.engine import DoomSession
from esm_lit.doom.level import level_world
from esm_lit.doom.wad import DEATHMATCH_START, LevelRef, level_things, resolve_level, split_spec
from esm_lit.sim.occupancy import reachable_mask
from esm_lit.sim.world import World
from esm_lit.source_data import SourceDataError

PREFIX = "doom:"
#: The engine's render size (W, H) when none is configured.
DEFAULT_RENDER = (160, 120)


def is_doom(name: str) -> bool:
    return str(name).startswith(PREFIX)


def world_name(level: str) -> str:
    """``dataset.levels`` entry -> world name ``doom:<level>``."""
    return level if is_doom(level) else PREFIX + str(level)


def level_ref(name: str) -> LevelRef:
    """The validated LevelRef of a ``doom:`` world name (SourceDataError naming ``dataset.levels``, the file or
    the level)."""
    try:
        return resolve_level(name[len(PREFIX):])
    except SourceDataError as e:
        raise SourceDataError(f"dataset.levels: {name[len(PREFIX):]!r}: {e}") from None


def folder(name: str) -> str:
    """Episode-id prefix of a Doom world: ``doom_<wad stem>_<level>``."""
    wad, level = split_spec(name[len(PREFIX):])
    stem = re.sub(r"\.wad$", "", wad.replace("\\", "/").rsplit("/", 1)[-1], flags=re.I)
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", f"doom_{stem}_{level or 'first'}").strip("_")


@functools.lru_cache(maxsize=2)
def session(ref: LevelRef, width: int, height: int) -> DoomSession:
    """The engine session of a level in this process (started once)."""
    return DoomSession(ref, width, height)


def reachable_area_m2(world: World, clearance_m: float, cell: float = 0.25) -> float:
    """Area (m²) of the free space reachable from ``world.start_pose`` at ``clearance_m`` (0 when the start is not
    free at that clearance)."""
    try:
        return float(reachable_mask(world, cell, clearance_m).mask.sum()) * cell * cell
    except ValueError:
        return 0.0


def load_world(name: str, start: tuple[float, float, float] | None = None, clearance_m: float = 0.4,
               render: tuple[int, int] = DEFAULT_RENDER, min_start_area_m2: float = 0.0) -> World:
    """The World of ``doom:<level>``. ``start``: (x m, y m, heading deg) in the world frame, or None for the
    level's player start (as the engine reports it); when the space reachable from the player start is under
    ``min_start_area_m2`` (a closet, a room behind a closed door), the level's deathmatch start (THINGS type 11)
    with the largest reachable area replaces it, if that area is larger."""
    ref = level_ref(name)
    s = session(ref, *render)
    sectors = s.sectors()
    if start is not None:
        pose = np.array([start[0], start[1], geo.wrap_angle(math.radians(start[2]))], np.float64)
        return level_world(ref, sectors, pose, name, clearance_m)
    p = s.pose_units()
    world = level_world(ref, sectors, geo.doom_to_world_pose(p[0], p[1], p[2]), name, clearance_m)
    if min_start_area_m2 <= 0 or reachable_area_m2(world, clearance_m) >= min_start_area_m2:
        return world
    best, best_area = world, reachable_area_m2(world, clearance_m)
    for x, y, ang, typ in level_things(ref):
        if typ != DEATHMATCH_START:
            continue
        try:
            w = level_world(ref, sectors, geo.doom_to_world_pose(x, y, ang), name, clearance_m)
        except SourceDataError:
            continue
        area = reachable_area_m2(w, clearance_m)
        if area > best_area:
            best, best_area = w, area
    return best
