"""World names of ``dataset.worlds`` -> Worlds (cached per process), their splits and folder names.

A name is a sim.presets name (``maze1``, ``maze:seed=3,rows=5``, ...), ``sdf:<path>`` (a Gazebo SDF world file,
sim/sdf.py; split "train" unless ``dataset.splits`` says otherwise) or ``doom:<wad>[:<MAP>]`` (a Doom level,
``dataset.levels``; doom/world.py, splits fixed by doom/splits.py).
"""
from __future__ import annotations

import functools
import os
import re
from pathlib import Path
from typing import Any

from esm_lit.doom import world as doom_world
from esm_lit.doom.splits import level_split
from esm_lit.sim import presets
from esm_lit.sim.sdf import load_sdf_world
from esm_lit.sim.world import World
from esm_lit.source_data import SourceDataError

SDF_PREFIX = "sdf:"


def file_stamp(path: str | Path) -> tuple[int, int] | None:
    """(mtime_ns, size) of a file (None when absent): in-process caches of file-backed inputs key on it."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size


def world_stamp(name: str) -> tuple[int, int] | None:
    """The file stamp of an ``sdf:<path>`` world or a Doom level's WAD (None for a preset name)."""
    if doom_world.is_doom(name):
        return file_stamp(doom_world.level_ref(name).wad)
    return file_stamp(Path(name[len(SDF_PREFIX):]).expanduser()) if name.startswith(SDF_PREFIX) else None


def get_world(name: str, d: Any = None) -> World:
    """The World called ``name`` (a sim.presets name, ``sdf:<path>`` for a Gazebo SDF world file, or ``doom:<level>``
    with the dataset settings ``d``); ValueError naming ``dataset.worlds`` for an unknown name or an unreadable SDF
    file (SourceDataError naming the WAD or level for a Doom level). Cached per process (SDF files by their
    modification stamp)."""
    if doom_world.is_doom(name):
        try:
            return doom_cached(name, *doom_args(d), world_stamp(name))
        except SourceDataError as e:
            if str(e).startswith("dataset.levels"):
                raise
            raise SourceDataError(f"dataset.levels: {name[len(doom_world.PREFIX):]!r}: {e}") from None
    return cached_world(name, world_stamp(name))


def doom_args(d: Any) -> tuple:
    """(start, clearance_m, render (W, H), min_start_area_m2) of a Doom level from the dataset settings (a
    DictConfig or dict)."""
    dm = (d or {}).get("doom") or {}
    start = dm.get("start")
    render = dm.get("render_size") or [doom_world.DEFAULT_RENDER[1], doom_world.DEFAULT_RENDER[0]]
    clearance = float(((d or {}).get("trajectory") or {}).get("clearance", 0.4))
    return ((None if start is None else tuple(float(v) for v in start)), clearance, (int(render[1]), int(render[0])),
            float(dm.get("min_start_area_m2") or 0.0))


@functools.lru_cache(maxsize=8)
def doom_cached(name: str, start: tuple | None, clearance: float, render: tuple[int, int], min_area: float,
                stamp: tuple[int, int] | None) -> World:
    """``get_world`` of a Doom level (the WAD's file stamp is the cache key)."""
    return doom_world.load_world(name, start, clearance, render, min_area)


@functools.lru_cache(maxsize=8)
def cached_world(name: str, stamp: tuple[int, int] | None) -> World:
    """``get_world`` for a given file stamp (the cache key)."""
    if name.startswith(SDF_PREFIX):
        path = Path(name[len(SDF_PREFIX):]).expanduser()
        if not path.is_file():
            raise ValueError(f"dataset.worlds: {name!r}: SDF file {str(path)!r} not found")
        try:
            return load_sdf_world(path, name=name)
        except ValueError as e:              # SourceDataError names the file
            raise ValueError(f"dataset.worlds: {name!r}: {e}") from None
    try:
        return presets.get_world(name)
    except (KeyError, ValueError) as e:
        raise ValueError(f"dataset.worlds: unknown world {name!r} ({e})") from None


def world_split(name: str, overrides: dict[str, str]) -> str:
    """The split of a world: ``dataset.splits`` overrides, else sim.presets.world_split ("train" for SDF)."""
    if doom_world.is_doom(name):
        return level_split(doom_world.level_ref(name), overrides.get(name))
    if name in overrides:
        return overrides[name]
    return "train" if name.startswith(SDF_PREFIX) else presets.world_split(name)


def _safe(name: str) -> str:
    """A world name as a folder-name fragment (seeded names hold ':', ',' and '=')."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


def world_folder(name: str) -> str:
    """The episode-id prefix / 2D3DS area folder of a world: ``sdf_<file stem>`` for SDF worlds, else ``_safe``."""
    if name.startswith(SDF_PREFIX):
        return "sdf_" + _safe(Path(name[len(SDF_PREFIX):]).stem)
    if doom_world.is_doom(name):
        return doom_world.folder(name)
    return _safe(name)
