"""Dataset settings (``dataset.*`` of a GenerateConfig, as a DictConfig or the plain dict the workers get): the
local map geometry, the planner's keyword arguments, the record file's poses, and the hash that marks an episode
made with other settings as stale. Imports nothing that loads numba (the parent process uses it)."""
from __future__ import annotations

import hashlib
import json
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from esm_lit import geometry as geo
from esm_lit.realdata.authors import record_poses as _read_record

#: Trajectory keys that are not TrajectorySpec (planner) fields.
_NOT_PLANNER = ("random_start", "record")


def map_geometry(maps: Any) -> tuple[int, float]:
    """(size, extent_m) of the local maps from ``maps.preset`` / ``maps.size`` / ``maps.extent_m``."""
    size, extent = (None, None)
    if maps["preset"] is not None:
        try:
            size, extent = geo.local_map_preset(maps["preset"])
        except ValueError as e:
            raise ValueError(f"dataset.maps.preset: {e}") from None
    size = maps["size"] if maps["size"] is not None else size
    extent = maps["extent_m"] if maps["extent_m"] is not None else extent
    if size is None or extent is None:
        raise ValueError("dataset.maps: give a preset or both size and extent_m")
    return int(size), float(extent)


def planner_kwargs(tr: Any) -> dict[str, Any]:
    """The TrajectorySpec keyword arguments of a ``dataset.trajectory`` node (or dict)."""
    return {k: tr[k] for k in tr if k not in _NOT_PLANNER}


def record_poses(path: str) -> np.ndarray:
    """(T, 3) agent poses of the ``dataset.trajectory.record`` file; ValueError naming the key for a bad file."""
    try:
        return _read_record(str(path))
    except ValueError as e:                  # SourceDataError names the file
        raise ValueError(f"dataset.trajectory.record: {e}") from None


def settings_hash(d: Any) -> str:
    """Hash of the dataset settings that shape an episode (an episode made with other settings is stale); with a
    record file, of its contents too."""
    keep = {k: d[k] for k in ("sensor", "laser", "maps", "trajectory", "noise")}
    if d.get("levels"):                      # Doom levels (kept out otherwise: simulator hashes stay as they were)
        keep["doom"] = d["doom"]
    rec = d["trajectory"].get("record")
    if rec is not None:
        keep["record_crc32"] = _file_crc32(str(rec))
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


def _file_crc32(path: str) -> int:
    try:
        return zlib.crc32(Path(path).read_bytes())
    except OSError as e:
        raise ValueError(f"dataset.trajectory.record: cannot read {path!r} ({e.strerror or e})") from None
