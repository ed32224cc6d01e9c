"""The on-disk episode format (version 1): write, read and validate one episode.

An episode is a folder ``<root>/<split>/<episode_id>/`` holding one ``.npy`` file per array plus ``meta.json``.
It is written into a temporary sibling folder and renamed into place, so a reader never sees half an episode.
``meta.json`` records every array's dtype, shape and CRC-32, so truncation and corruption raise
``EpisodeError`` naming the file. docs/episode_format.md is the user-facing description.

Arrays (T = steps, N = local map side in cells, H x W = camera image):

=================  ==========  ============  ====================================================================
name               dtype       shape         meaning
=================  ==========  ============  ====================================================================
frames             uint8       (T, H, W, 3)  egocentric RGB camera frames
depth              float16     (T, H, W)     per-pixel depth along the optical axis, metres (optional)
pose               float64     (T, 3)        true agent pose (x, y, theta) in the world frame (geometry.py)
delta              float64     (T, 3)        true egomotion (dx, dy, dtheta) from step t-1 to t; row 0 = 0
delta_measured     float64     (T, 3)        measured (noisy) egomotion, what the HDU reports
pose_measured      float64     (T, 3)        poses integrated from ``delta_measured`` starting at ``pose[0]``
local_map          uint8       (T, N, N)     current-step free fraction x 255 (egocentric, geometry.py)
accum_map          uint8       (T, N, N)     free fraction seen in the last ``accum_window`` steps, frame of t
global_free        uint8       (Hg, Wg)      free fraction seen over the whole episode, world frame
global_free_steps  int32       (K,)          steps t_k of ``global_free_at`` (dataset.maps.global_steps)
global_free_at     uint8       (K, Hg, Wg)   free fraction seen in steps [0, t_k), world frame
occupancy          uint8       (Hg, Wg)      fraction of the cell covered by laser-blocking geometry, x 255
place_label        int16       (T,)          id of the decal (digit) most visible in the frame, -1 if none
scan_ranges        float32     (T, R)        laser ranges (m) of each step's scan, rays as in meta sensor.laser
window_starts      int32       (W,)          first steps of the fixed training/evaluation windows
window_accum       uint8       (W, k, N, N)  free fraction seen over steps s..s+j (s = window_starts[w]),
                                             in the frame of step s+j; k = sensor.accum_window
=================  ==========  ============  ====================================================================

Free-fraction maps: 255 = the whole cell was seen free by the laser, 0 = unknown or occupied.
"""
from __future__ import annotations

import json
import os
import shutil
import uuid
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

FORMAT_VERSION = 1

#: name -> (dtype, number of dimensions, required)
ARRAY_SPECS: dict[str, tuple[str, int, bool]] = {
    "frames": ("uint8", 4, True),
    "depth": ("float16", 3, False),
    "pose": ("float64", 2, True),
    "delta": ("float64", 2, True),
    "delta_measured": ("float64", 2, True),
    "pose_measured": ("float64", 2, True),
    "local_map": ("uint8", 3, True),
    "accum_map": ("uint8", 3, True),
    "global_free": ("uint8", 2, False),
    "global_free_steps": ("int32", 1, False),
    "global_free_at": ("uint8", 3, False),
    "occupancy": ("uint8", 2, False),
    "place_label": ("int16", 1, False),
    "scan_ranges": ("float32", 2, False),
    "window_starts": ("int32", 1, False),
    "window_accum": ("uint8", 4, False),
}
#: arrays whose first axis is time
PER_STEP = ("frames", "depth", "pose", "delta", "delta_measured", "pose_measured", "local_map", "accum_map",
            "place_label", "scan_ranges")


class EpisodeError(ValueError):
    """A malformed, truncated or corrupted episode; the message names the offending file."""


@dataclass
class Episode:
    """One episode in memory. ``arrays`` maps names of ``ARRAY_SPECS`` to numpy arrays; ``meta`` is JSON-able.

    Required meta keys: ``episode_id`` (str), ``world`` (dict with at least ``name``), ``split`` (str),
    ``sensor`` (dict: ``image_size`` [H, W], ``hfov_deg``, ``map_size`` N, ``map_extent_m``, ``accum_window``).
    Optional: ``global_map`` (``origin`` [x0, y0], ``cell_m``), ``noise``, ``source``.
    """

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        return int(self.arrays["pose"].shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    # convenience views in model units --------------------------------------------------------------------
    def map_float(self, name: str = "accum_map") -> np.ndarray:
        """A uint8 free-fraction map array as float32 in [0, 1]."""
        return self.arrays[name].astype(np.float32) / 255.0


def validate_arrays(arrays: dict[str, np.ndarray], where: str = "episode") -> None:
    """Check names, dtypes, ranks and that per-step arrays agree on T; raise EpisodeError naming ``where``."""
    for name, (dtype, ndim, required) in ARRAY_SPECS.items():
        if name not in arrays:
            if required:
                raise EpisodeError(f"{where}: missing required array {name!r}")
            continue
        a = arrays[name]
        if str(a.dtype) != dtype or a.ndim != ndim:
            raise EpisodeError(f"{where}: array {name!r} has dtype {a.dtype} and shape {a.shape}; "
                               f"expected dtype {dtype} with {ndim} dimensions")
    unknown = set(arrays) - set(ARRAY_SPECS)
    if unknown:
        raise EpisodeError(f"{where}: unknown arrays {sorted(unknown)}")
    T = arrays["pose"].shape[0]
    if T < 1:
        raise EpisodeError(f"{where}: episode has no steps")
    for name in PER_STEP:
        if name in arrays and arrays[name].shape[0] != T:
            raise EpisodeError(f"{where}: array {name!r} has {arrays[name].shape[0]} steps, pose has {T}")
    for name in ("pose", "delta", "delta_measured", "pose_measured"):
        if arrays[name].shape[1] != 3:
            raise EpisodeError(f"{where}: array {name!r} must be (T, 3), got {arrays[name].shape}")
        if not np.isfinite(arrays[name]).all():
            raise EpisodeError(f"{where}: array {name!r} has non-finite values")
    if arrays["frames"].shape[-1] != 3:
        raise EpisodeError(f"{where}: frames must be (T, H, W, 3) RGB, got {arrays['frames'].shape}")
    n = arrays["local_map"].shape[1:]
    if arrays["accum_map"].shape[1:] != n or n[0] != n[1]:
        raise EpisodeError(f"{where}: local_map {arrays['local_map'].shape} and accum_map "
                           f"{arrays['accum_map'].shape} must be (T, N, N) alike")
    if ("window_starts" in arrays) != ("window_accum" in arrays):
        raise EpisodeError(f"{where}: window_starts and window_accum come together")
    if "window_accum" in arrays:
        ws, wa = arrays["window_starts"], arrays["window_accum"]
        if wa.shape[0] != ws.shape[0] or wa.shape[2:] != n:
            raise EpisodeError(f"{where}: window_accum {wa.shape} must be (W={ws.shape[0]}, k, {n[0]}, {n[1]})")
        if ws.size and (ws.min() < 0 or ws.max() + wa.shape[1] > T):
            raise EpisodeError(f"{where}: window_starts run past the episode's {T} steps")


def _crc(a: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(a).view(np.uint8).reshape(-1)) & 0xFFFFFFFF


def _write_json_atomic(path: Path, obj: Any) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1, sort_keys=True)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_episode(episode: Episode, folder: str | os.PathLike) -> Path:
    """Write ``episode`` atomically to ``folder`` (replacing an existing one). Returns the folder path."""
    folder = Path(folder)
    validate_arrays(episode.arrays, where=str(folder))
    for key in ("episode_id", "world", "split", "sensor"):
        if key not in episode.meta:
            raise EpisodeError(f"{folder}: meta lacks required key {key!r}")
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.with_name(f".tmp-{folder.name}-{uuid.uuid4().hex[:8]}")
    tmp.mkdir()
    try:
        entries = {}
        for name, a in episode.arrays.items():
            a = np.ascontiguousarray(a)
            np.save(tmp / f"{name}.npy", a, allow_pickle=False)
            entries[name] = {"dtype": str(a.dtype), "shape": list(a.shape), "crc32": _crc(a)}
        meta = dict(episode.meta)
        meta["format_version"] = FORMAT_VERSION
        meta["n_steps"] = int(episode.arrays["pose"].shape[0])
        meta["arrays"] = entries
        _write_json_atomic(tmp / "meta.json", meta)
        if folder.exists():
            old = folder.with_name(f".old-{folder.name}-{uuid.uuid4().hex[:8]}")
            os.rename(folder, old)
            os.rename(tmp, folder)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def read_meta(folder: str | os.PathLike) -> dict[str, Any]:
    """Read and check ``meta.json`` of an episode folder; EpisodeError naming the file on any problem."""
    path = Path(folder) / "meta.json"
    try:
        with open(path) as f:
            meta = json.load(f)
    except FileNotFoundError:
        raise EpisodeError(f"{path}: missing (not an episode folder, or an unfinished write)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise EpisodeError(f"{path}: not valid JSON ({e})") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise EpisodeError(f"{path}: format_version {meta.get('format_version')!r}, this esm_lit reads "
                           f"{FORMAT_VERSION}")
    if not isinstance(meta.get("arrays"), dict):
        raise EpisodeError(f"{path}: no 'arrays' table")
    return meta


def read_episode(folder: str | os.PathLike, names: list[str] | None = None, mmap: bool = False,
                 verify: bool | None = None) -> Episode:
    """Read an episode folder.

    names: arrays to load (default all). mmap: memory-map the arrays (read-only) instead of loading them.
    verify: check CRC-32 checksums (default: True unless ``mmap``). Shapes and dtypes are always checked.
    Raises EpisodeError naming the file for a missing, truncated, corrupted or inconsistent array.
    """
    folder = Path(folder)
    meta = read_meta(folder)
    if verify is None:
        verify = not mmap
    table = meta["arrays"]
    wanted = list(table) if names is None else list(names)
    arrays: dict[str, np.ndarray] = {}
    for name in wanted:
        if name not in table:
            raise EpisodeError(f"{folder / 'meta.json'}: episode has no array {name!r}")
        path = folder / f"{name}.npy"
        spec = table[name]
        try:
            a = np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
        except FileNotFoundError:
            raise EpisodeError(f"{path}: missing") from None
        except (ValueError, OSError, EOFError) as e:
            raise EpisodeError(f"{path}: unreadable or truncated ({e})") from None
        if str(a.dtype) != spec["dtype"] or list(a.shape) != list(spec["shape"]):
            raise EpisodeError(f"{path}: dtype {a.dtype} shape {list(a.shape)} disagree with meta.json "
                               f"({spec['dtype']} {spec['shape']})")
        if verify and _crc(a) != spec["crc32"]:
            raise EpisodeError(f"{path}: checksum mismatch (corrupted file)")
        arrays[name] = a
    if names is None:
        validate_arrays(arrays, where=str(folder))
    meta = {k: v for k, v in meta.items() if k != "arrays"}
    return Episode(arrays=arrays, meta=meta)


def is_complete(folder: str | os.PathLike, verify: bool = True) -> bool:
    """True when ``folder`` holds a readable, checksum-valid episode (used to skip finished work)."""
    try:
        read_episode(folder, verify=verify)
        return True
    except EpisodeError:
        return False
