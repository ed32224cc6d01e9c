"""The on-disk episode format (version 1): write, read and validate one episode.

An episode is a folder ``<root>/<split>/<episode_id>/`` holding one ``.npy`` file per array plus ``meta.json``.
It is written into a temporary sibling folder and renamed into place, so a reader never sees half an episode.
``meta.json`` records every array's dtype, shape and CRC-32, so truncation and corruption raise
``EpisodeError`` naming the file. docs/episode_format.md is the user-facing description.

``read_episode`` verifies an episode (CRC-32 of every array, the meta fields, the array contract of
``validate_arrays``) the first time a process opens it, memory-mapped or not; the result is cached by file identity
(path, size, mtime_ns, inode of ``meta.json`` and of every array file), so each episode costs one read per process
and a file changed afterwards is verified again.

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

import errno
import fcntl
import json
import math
import os
import shutil
import uuid
import zlib
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from esm_lit.atomic import atomic_open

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
    """Check names, dtypes, ranks, that per-step arrays agree on T, finite poses/egomotion, window starts within the
    episode and the world-frame maps alike; raise EpisodeError naming ``where`` and the array."""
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
    if "place_label" in arrays and arrays["place_label"].size and arrays["place_label"].min() < -1:
        raise EpisodeError(f"{where}: array 'place_label' has values below -1 (-1 = no decal)")
    if ("window_starts" in arrays) != ("window_accum" in arrays):
        raise EpisodeError(f"{where}: window_starts and window_accum come together")
    if "window_accum" in arrays:
        ws, wa = arrays["window_starts"], arrays["window_accum"]
        if wa.shape[0] != ws.shape[0] or wa.shape[1] < 1 or wa.shape[2:] != n:
            raise EpisodeError(f"{where}: window_accum {wa.shape} must be (W={ws.shape[0]}, k >= 1, {n[0]}, {n[1]})")
        if ws.size and (ws.min() < 0 or int(ws.max()) + wa.shape[1] > T):
            raise EpisodeError(f"{where}: array 'window_starts' holds starts outside [0, {T - wa.shape[1]}] "
                               f"(min {int(ws.min())}, max {int(ws.max())}; windows of {wa.shape[1]} steps in "
                               f"{T} steps)")
    if ("global_free_steps" in arrays) != ("global_free_at" in arrays):
        raise EpisodeError(f"{where}: global_free_steps and global_free_at come together")
    g = arrays["global_free"].shape if "global_free" in arrays else None
    if "occupancy" in arrays and g is not None and arrays["occupancy"].shape != g:
        raise EpisodeError(f"{where}: occupancy {arrays['occupancy'].shape} and global_free {g} must be alike")
    if "global_free_at" in arrays:
        st, at = arrays["global_free_steps"], arrays["global_free_at"]
        if at.shape[0] != st.shape[0] or (g is not None and at.shape[1:] != g):
            raise EpisodeError(f"{where}: global_free_at {at.shape} must be (K={st.shape[0]}, Hg, Wg) like "
                               f"global_free {g}")
        if st.size and (st.min() < 0 or st.max() > T or (np.diff(st.astype(np.int64)) <= 0).any()):
            raise EpisodeError(f"{where}: array 'global_free_steps' must increase strictly within [0, {T}]")


def _crc(a: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(a).view(np.uint8).reshape(-1)) & 0xFFFFFFFF


def _write_json_atomic(path: Path, obj: Any) -> None:
    with atomic_open(path, "w") as f:
        json.dump(obj, f, indent=1, sort_keys=True)


# ----------------------------------------------------------------------------------------------------------------
# Writing, with locks: a writer holds an exclusive flock on its own temporary folder while it fills it (so a stale
# one, whose writer died, can be told from a live one), and on the parent folder while it swaps the new episode in
# (so two writers of the same episode leave one complete episode and no leftovers). flock needs no lock files.
# ----------------------------------------------------------------------------------------------------------------
TMP_PREFIX, OLD_PREFIX = ".tmp-", ".old-"


@contextmanager
def dir_lock(path: Path, blocking: bool = True) -> Iterator[bool]:
    """Exclusive flock on the folder ``path``; yields False when ``blocking=False`` and another process holds it.
    Filesystems without flock (some network mounts) yield True without a lock."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        except OSError as e:
            if e.errno not in (errno.ENOLCK, errno.EINVAL, errno.EBADF, errno.EOPNOTSUPP):
                raise
        yield True
    finally:
        os.close(fd)


def write_episode(episode: Episode, folder: str | os.PathLike) -> Path:
    """Write ``episode`` atomically to ``folder`` (replacing an existing one). Returns the folder path.

    Safe against a concurrent writer of the same folder: the last one to finish wins, no ``.tmp-``/``.old-``
    folder is left. On any error (e.g. a full disk) the temporary folder is removed and ``folder`` is unchanged.
    """
    folder = Path(folder)
    validate_arrays(episode.arrays, where=str(folder))
    for key in ("episode_id", "world", "split", "sensor"):
        if key not in episode.meta:
            raise EpisodeError(f"{folder}: meta lacks required key {key!r}")
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.with_name(f"{TMP_PREFIX}{folder.name}-{uuid.uuid4().hex[:8]}")
    tmp.mkdir()
    try:
        with dir_lock(tmp):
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
            with dir_lock(folder.parent):
                if folder.exists() or folder.is_symlink():
                    old = folder.with_name(f"{OLD_PREFIX}{folder.name}-{uuid.uuid4().hex[:8]}")
                    os.rename(folder, old)
                    os.rename(tmp, folder)
                    if old.is_symlink():
                        old.unlink()
                    else:
                        shutil.rmtree(old, ignore_errors=True)
                else:
                    os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def remove_stale(parent: str | os.PathLike) -> list[Path]:
    """Remove the ``.tmp-*`` / ``.old-*`` folders that ``write_episode`` left in ``parent`` when its process died
    (a live writer's folders are kept: they are locked). Returns the removed paths."""
    parent = Path(parent)
    removed: list[Path] = []
    if not parent.is_dir():
        return removed
    for p in sorted(parent.iterdir()):
        if p.is_symlink() or not p.is_dir():
            continue
        if p.name.startswith(TMP_PREFIX):
            with dir_lock(p, blocking=False) as free:
                if free:
                    shutil.rmtree(p, ignore_errors=True)
                    removed.append(p)
        elif p.name.startswith(OLD_PREFIX):
            with dir_lock(parent):          # an .old- folder lives only inside a writer's swap
                if p.exists():
                    shutil.rmtree(p, ignore_errors=True)
                    removed.append(p)
    return removed


# ----------------------------------------------------------------------------------------------------------------
# Reading and verification
# ----------------------------------------------------------------------------------------------------------------
MAX_STEPS = 10**9  # n_steps above this is a corrupted meta.json, not an episode


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_meta(meta: Any, path: str | os.PathLike) -> None:
    """Check the fields of a loaded ``meta.json`` (format_version, episode_id, split, world.name, sensor, n_steps,
    the arrays table, global_map); EpisodeError naming ``path`` and the field."""
    path = str(path)
    if not isinstance(meta, dict):
        raise EpisodeError(f"{path}: not a JSON object")
    if meta.get("format_version") != FORMAT_VERSION:
        raise EpisodeError(f"{path}: format_version {meta.get('format_version')!r}, this esm_lit reads "
                           f"{FORMAT_VERSION}")
    for key in ("episode_id", "split"):
        if not isinstance(meta.get(key), str) or not meta[key]:
            raise EpisodeError(f"{path}: field {key!r} must be a non-empty string, got {meta.get(key)!r}")
    if not isinstance(meta.get("world"), dict) or not isinstance(meta["world"].get("name"), str):
        raise EpisodeError(f"{path}: field 'world' must be an object with a string 'name', got {meta.get('world')!r}")
    sensor = meta.get("sensor")
    if not isinstance(sensor, dict):
        raise EpisodeError(f"{path}: field 'sensor' must be an object, got {sensor!r}")
    for key in ("map_size", "accum_window"):
        if key in sensor and not (_is_int(sensor[key]) and sensor[key] >= 1):
            raise EpisodeError(f"{path}: field 'sensor.{key}' must be a positive integer, got {sensor[key]!r}")
    for key in ("map_extent_m", "hfov_deg"):
        if key in sensor and not (_is_num(sensor[key]) and sensor[key] > 0):
            raise EpisodeError(f"{path}: field 'sensor.{key}' must be a positive number, got {sensor[key]!r}")
    if "image_size" in sensor:
        im = sensor["image_size"]
        if not (isinstance(im, list) and len(im) == 2 and all(_is_int(v) and v >= 1 for v in im)):
            raise EpisodeError(f"{path}: field 'sensor.image_size' must be [H, W] positive integers, got {im!r}")
    gm = meta.get("global_map")
    if gm is not None:
        if not isinstance(gm, dict):
            raise EpisodeError(f"{path}: field 'global_map' must be an object, got {gm!r}")
        o = gm.get("origin")
        if "origin" in gm and not (isinstance(o, list) and len(o) == 2 and all(_is_num(v) for v in o)):
            raise EpisodeError(f"{path}: field 'global_map.origin' must be [x0, y0] finite numbers, got {o!r}")
        if "cell_m" in gm and not (_is_num(gm["cell_m"]) and gm["cell_m"] > 0):
            raise EpisodeError(f"{path}: field 'global_map.cell_m' must be a positive number, got {gm['cell_m']!r}")
    table = meta.get("arrays")
    if not isinstance(table, dict):
        raise EpisodeError(f"{path}: no 'arrays' table")
    for name, (dtype, ndim, required) in ARRAY_SPECS.items():
        if name not in table:
            if required:
                raise EpisodeError(f"{path}: field 'arrays' lacks the required array {name!r}")
            continue
        e = table[name]
        f = f"{path}: field 'arrays.{name}"
        if not isinstance(e, dict):
            raise EpisodeError(f"{f}' must be an object with dtype, shape, crc32, got {e!r}")
        if e.get("dtype") != dtype:
            raise EpisodeError(f"{f}.dtype' is {e.get('dtype')!r}, the format says {dtype!r}")
        sh = e.get("shape")
        if not (isinstance(sh, list) and len(sh) == ndim and all(_is_int(v) and 0 <= v <= 2**40 for v in sh)):
            raise EpisodeError(f"{f}.shape' must be {ndim} non-negative integers, got {sh!r}")
        c = e.get("crc32")
        if not (_is_int(c) and 0 <= c < 2**32):
            raise EpisodeError(f"{f}.crc32' must be an unsigned 32-bit integer, got {c!r}")
    unknown = sorted(set(table) - set(ARRAY_SPECS))
    if unknown:
        raise EpisodeError(f"{path}: field 'arrays' names unknown arrays {unknown}")
    T = meta.get("n_steps")
    if not (_is_int(T) and 1 <= T <= MAX_STEPS):
        raise EpisodeError(f"{path}: field 'n_steps' must be an integer in [1, {MAX_STEPS}], got {T!r}")
    for name in PER_STEP:
        if name in table and table[name]["shape"][0] != T:
            raise EpisodeError(f"{path}: field 'arrays.{name}.shape' has {table[name]['shape'][0]} steps, "
                               f"n_steps is {T}")


def read_meta(folder: str | os.PathLike) -> dict[str, Any]:
    """Read and check ``meta.json`` of an episode folder (``check_meta``); EpisodeError naming the file."""
    path = Path(folder) / "meta.json"
    try:
        with open(path) as f:
            meta = json.load(f)
    except FileNotFoundError:
        raise EpisodeError(f"{path}: missing (not an episode folder, or an unfinished write)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise EpisodeError(f"{path}: not valid JSON ({e})") from None
    except (IsADirectoryError, NotADirectoryError, PermissionError) as e:
        raise EpisodeError(f"{path}: unreadable ({e.strerror})") from None
    check_meta(meta, path)
    return meta


#: realpath of an episode folder -> identity of its files when it was last verified in this process
_VERIFIED: dict[str, tuple] = {}


def _identity(folder: Path, table: dict[str, Any]) -> tuple:
    """(name, size, mtime_ns, inode) of meta.json and every listed array file; EpisodeError for a missing one or a
    file that is not inside ``folder`` (a symlink out of the episode)."""
    real = folder.resolve()
    out = []
    for name in ("meta.json", *(f"{n}.npy" for n in sorted(table))):
        p = folder / name
        try:
            rp = p.resolve(strict=True)
            st = os.stat(rp)
        except FileNotFoundError:
            raise EpisodeError(f"{p}: missing") from None
        except OSError as e:
            raise EpisodeError(f"{p}: unreadable ({e.strerror})") from None
        if rp.parent != real:
            raise EpisodeError(f"{p}: points outside its episode folder (to {rp})")
        out.append((name, st.st_size, st.st_mtime_ns, st.st_ino))
    return tuple(out)


def _load(path: Path, spec: dict[str, Any], mmap: bool) -> np.ndarray:
    try:
        a = np.load(path, mmap_mode="r" if mmap else None, allow_pickle=False)
    except FileNotFoundError:
        raise EpisodeError(f"{path}: missing") from None
    except (ValueError, OSError, EOFError) as e:
        raise EpisodeError(f"{path}: unreadable or truncated ({e})") from None
    if not isinstance(a, np.ndarray) or str(a.dtype) != spec["dtype"] or list(a.shape) != list(spec["shape"]):
        raise EpisodeError(f"{path}: dtype {getattr(a, 'dtype', None)} shape {list(getattr(a, 'shape', []))} "
                           f"disagree with meta.json ({spec['dtype']} {spec['shape']})")
    return a


def verify_episode(folder: str | os.PathLike) -> dict[str, Any]:
    """Fully check an episode once per process: meta fields, every array's CRC-32, ``validate_arrays``. Cached by
    the identity of its files (path, size, mtime_ns, inode), so a second call costs a few ``stat``s. Returns the
    meta (with its ``arrays`` table). EpisodeError naming the folder/file and the field."""
    folder = Path(folder)
    meta = read_meta(folder)
    table = meta["arrays"]
    key = _identity(folder, table)
    real = str(folder.resolve())
    if _VERIFIED.get(real) == key:
        return meta
    arrays = {}
    for name, spec in table.items():
        path = folder / f"{name}.npy"
        a = _load(path, spec, mmap=True)
        if _crc(a) != spec["crc32"]:
            raise EpisodeError(f"{path}: checksum mismatch (corrupted file)")
        arrays[name] = a
    validate_arrays(arrays, where=str(folder))
    _VERIFIED[real] = key
    return meta


def verified_keys(folders: list[str | os.PathLike]) -> dict[str, tuple]:
    """This process's verification records of ``folders`` (to hand to worker processes: ``trust_verified``)."""
    out = {}
    for f in folders:
        real = str(Path(f).resolve())
        if real in _VERIFIED:
            out[real] = _VERIFIED[real]
    return out


def trust_verified(keys: dict[str, tuple]) -> None:
    """Adopt verification records made by a parent process; a file changed since (other identity) is verified
    again when opened."""
    for real, key in keys.items():
        _VERIFIED.setdefault(real, key)


def read_episode(folder: str | os.PathLike, names: list[str] | None = None, mmap: bool = False,
                 verify: bool | None = None) -> Episode:
    """Read an episode folder.

    names: arrays to load (default all). mmap: memory-map the arrays (read-only) instead of loading them.
    verify: check the whole episode first (``verify_episode``: CRC-32s, meta fields, array contract; once per
    process and file identity), default True; False checks only meta.json and each loaded array's dtype/shape
    (and the array contract when all arrays are loaded).
    Raises EpisodeError naming the file for a missing, truncated, corrupted or inconsistent array.
    """
    folder = Path(folder)
    meta = verify_episode(folder) if verify is None or verify else read_meta(folder)
    table = meta["arrays"]
    wanted = list(table) if names is None else list(names)
    arrays: dict[str, np.ndarray] = {}
    for name in wanted:
        if name not in table:
            raise EpisodeError(f"{folder / 'meta.json'}: episode has no array {name!r}")
        arrays[name] = _load(folder / f"{name}.npy", table[name], mmap)
    if names is None and verify is False:
        validate_arrays(arrays, where=str(folder))
    meta = {k: v for k, v in meta.items() if k != "arrays"}
    return Episode(arrays=arrays, meta=meta)


def is_complete(folder: str | os.PathLike, verify: bool = True) -> bool:
    """True when ``folder`` holds a readable, checksum-valid episode (used to skip finished work)."""
    try:
        if verify:
            verify_episode(folder)
        else:
            read_episode(folder, verify=False)
        return True
    except EpisodeError:
        return False
