"""World names of ``dataset.worlds`` -> Worlds (cached per process), their splits and folder names.

A name is a sim.presets name (``maze1``, ``maze:seed=3,rows=5``, ...) or ``sdf:<path>`` (a Gazebo SDF world file,
sim/sdf.py; split "train" unless ``dataset.splits`` says otherwise).
"""
from __future__ import annotations

import functools
import os
import re
from pathlib import Path

from esm_lit.sim import presets
from esm_lit.sim.sdf import load_sdf_world
from esm_lit.sim.world import World

SDF_PREFIX = "sdf:"


def file_stamp(path: str | Path) -> tuple[int, int] | None:
    """(mtime_ns, size) of a file (None when absent): in-process caches of file-backed inputs key on it."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size


def world_stamp(name: str) -> tuple[int, int] | None:
    """The file stamp of an ``sdf:<path>`` world (None for a preset name)."""
    return file_stamp(Path(name[len(SDF_PREFIX):]).expanduser()) if name.startswith(SDF_PREFIX) else None


def get_world(name: str) -> World:
    """The World called ``name`` (a sim.presets name, or ``sdf:<path>`` for a Gazebo SDF world file); ValueError
    naming ``dataset.worlds`` for an unknown name or an unreadable SDF file. Cached per process (SDF files by
    their modification stamp)."""
    return cached_world(name, world_stamp(name))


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
    return _safe(name)
