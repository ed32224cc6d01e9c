"""The authors' released data (authors_code.md §2) -> esm_lit episodes.

Layout of one world folder ``Data/world<N>/``::

    camera_wd/camera_<f>.jpg           640x480 RGB, frame f = 1..F
    map_global_local/map_<i>_<k>.jpg   256x256 current-frame free space of frame f = i+k-1 (agent centred)
    map_global/map_<i>_<k>.jpg         256x256 free space accumulated over frames i..i+k-1, frame of i+k-1
    (map/, map_converted/              raw laser maps; not needed)

plus a pose table (``poseWorld<N>.mat`` or ``rec_world<N>.txt``: rows [f, x, y, yaw, code], robot *body* pose).
Window starts i are 1, 11, 21, ... with k = 1..32.

Conversions (geometry.py conventions):

* pose: ``(x, y, wrap(yaw + pi))`` -- the camera and laser look along body -x, so the viewing heading is yaw + pi;
  the position is the body origin, where the authors' MATLAB placed every laser map (their 0.2 m sensor offset
  is ignored there, so it is here too). delta = ``geometry.deltas_from_poses(pose)``.
* maps: their egocentric maps have forward up, camera-right = +col, agent at the centre, 0.06 m/px (15.36 m):
  our convention exactly (image-left = agent's left). A map is binarised at 128, its central
  ``map_extent_m / 0.06`` px are kept, and it is area-averaged to ``map_size`` cells -> free fraction x 255.
  Their agent sits at 1-based pixel (130, 129), i.e. 1.5 px (0.09 m) behind and 0.5 px right of the exact centre;
  that offset (< 0.2 cells at 32) is left as it is.
* local_map[t] = map_global_local of frame t; window_starts/window_accum = every complete ``map_global`` window
  (start i-1 as a 0-based step); accum_map[t] = map_global of the earliest window holding t (22..32 steps of
  history once past the first window, shorter before).
* delta_measured = delta, pose_measured = pose (the release has no odometry noise).

The episode spans frames 1..L, L = the last frame that has a current-frame map; any camera frames after it (the
authors' windows ``i = 1:10:(F-32)`` for F camera frames stop 1..10 frames before the end) are counted in
``meta['source']['unmapped_trailing_frames']`` and logged. SourceDataError naming the file(s), before the frames
are decoded: a gap anywhere inside 1..L, fewer pose rows than frames, an unreadable image, two files naming one
frame (``map_1_05.jpg`` and ``map_1_5.jpg``), current-frame maps of one frame from two windows whose free-space
masks (>= 128) differ, a window start of ``1:10:(F-32)`` that is absent between present ones, or absent after the
last present one. The last case (an incomplete release) is accepted with ``truncate=True``: the episode then ends
at L as the maps do, and ``meta['source']['truncated']`` lists the missing window starts.
"""
from __future__ import annotations

import logging
import math
import os
import re
from pathlib import Path

import cv2
import numpy as np

from esm_lit import geometry
from esm_lit.episodes.format import Episode
from esm_lit.realdata.cache import ConversionJob, build_dataset
from esm_lit.realdata.io import read_gray, read_rgb
from esm_lit.realdata.matfiles import load_pose_table
from esm_lit.source_data import SourceDataError

log = logging.getLogger(__name__)

#: The authors' map geometry: 256 px of 0.06 m, and their camera (URDF myCylinder: 2.4 rad horizontal FOV).
AUTHORS_MAP_PX = 256
AUTHORS_MAP_CELL_M = 0.06
AUTHORS_HFOV_DEG = math.degrees(2.4)
AUTHORS_WINDOW = 32
#: the authors' window starts are 1, 1 + 10, ... (MATLAB ``1:10:(N-32)``, authors_code.md §4.3)
AUTHORS_WINDOW_STRIDE = 10

_CAMERA_RE = re.compile(r"^camera_(\d+)\.jpg$")
_MAP_RE = re.compile(r"^map_(\d+)_(\d+)\.jpg$")


def body_to_agent_pose(table: np.ndarray) -> np.ndarray:
    """Pose rows [f, x, y, yaw, ...] (K, >=4) of the robot body -> agent poses (K, 3) (x, y, yaw + pi wrapped)."""
    t = np.asarray(table, dtype=np.float64)
    return np.stack([t[:, 1], t[:, 2], geometry.wrap_angle(t[:, 3] + np.pi)], axis=-1)


def record_poses(record_path: str | os.PathLike, frames: tuple[int, int] | None = None) -> np.ndarray:
    """Agent poses (T, 3) of a record file's rows (``rec_*.txt`` / ``pose*.mat``; body pose -> agent pose).

    frames: (first, last) 1-based inclusive rows (default all). SourceDataError naming the file for a bad range or
    fewer than 2 poses."""
    record_path = Path(record_path)
    table = load_pose_table(record_path)
    if frames is not None:
        lo, hi = int(frames[0]), int(frames[1])
        if not 1 <= lo <= hi <= table.shape[0]:
            raise SourceDataError(f"{record_path}: frames {frames} outside rows 1..{table.shape[0]}")
        table = table[lo - 1:hi]
    if table.shape[0] < 2:
        raise SourceDataError(f"{record_path}: a trajectory needs at least 2 poses")
    return body_to_agent_pose(table)


def authors_map_to_free(img: np.ndarray, map_size: int, map_extent_m: float, where: str = "map") -> np.ndarray:
    """One of the authors' 256x256 egocentric grey maps (uint8) -> our free-fraction map uint8 (map_size, map_size).

    Binarise at 128, keep the central ``map_extent_m / 0.06`` px, area-average down to ``map_size`` cells.
    """
    if img.shape != (AUTHORS_MAP_PX, AUTHORS_MAP_PX):
        raise SourceDataError(f"{where}: expected a {AUTHORS_MAP_PX}x{AUTHORS_MAP_PX} map, got {img.shape}")
    px = map_extent_m / AUTHORS_MAP_CELL_M
    n_px = int(round(px))
    if abs(px - n_px) > 1e-6 or n_px > AUTHORS_MAP_PX or n_px < map_size:
        raise SourceDataError(f"{where}: map_extent_m={map_extent_m} must be a whole number of 0.06 m pixels, "
                              f"at most {AUTHORS_MAP_PX * AUTHORS_MAP_CELL_M:.2f} m and at least map_size pixels")
    free = (img >= 128).astype(np.float64)
    o = (AUTHORS_MAP_PX - n_px) // 2
    free = free[o:o + n_px, o:o + n_px]
    if n_px % map_size == 0:
        frac = geometry.block_mean(free, n_px // map_size)
    else:
        frac = cv2.resize(free, (map_size, map_size), interpolation=cv2.INTER_AREA)
    return np.clip(np.round(frac * 255.0), 0, 255).astype(np.uint8)


def _scan(folder: Path, pattern: re.Pattern) -> dict[tuple[int, ...], Path]:
    """{numbers in the name: file} of the files of ``folder`` matching ``pattern``; SourceDataError naming both
    files when two names give the same numbers (``camera_05.jpg`` and ``camera_5.jpg``)."""
    if not folder.is_dir():
        raise SourceDataError(f"{folder}: missing folder")
    out: dict[tuple[int, ...], Path] = {}
    for p in sorted(folder.iterdir()):
        m = pattern.match(p.name)
        if m:
            key = tuple(int(g) for g in m.groups())
            if key in out:
                what = f"frame {key[0]}" if len(key) == 1 else f"map (window {key[0]}, step {key[1]})"
                raise SourceDataError(f"{out[key]} and {p}: two files name the same {what}; keep one")
            out[key] = p
    return out


def _free_mask(path: Path) -> np.ndarray:
    return read_gray(path) >= 128


def _check_duplicate_local_maps(local: dict[tuple[int, int], Path]) -> None:
    """Current-frame maps of one frame from several windows must give the same free-space mask (>= 128, the
    binarisation of ``authors_map_to_free``); byte-identical files are not decoded."""
    by_frame: dict[int, list[Path]] = {}
    for (i, k), p in sorted(local.items()):
        by_frame.setdefault(i + k - 1, []).append(p)
    for f, paths in sorted(by_frame.items()):
        if len(paths) < 2:
            continue
        first = paths[0].read_bytes()
        mask = None
        for other in paths[1:]:
            if other.read_bytes() == first:
                continue
            mask = _free_mask(paths[0]) if mask is None else mask
            m2 = _free_mask(other)
            if m2.shape != mask.shape or (m2 != mask).any():
                n = "shape" if m2.shape != mask.shape else f"{int((m2 != mask).sum())} pixels"
                raise SourceDataError(f"{paths[0]} and {other}: current-frame maps of frame {f} from two windows "
                                      f"disagree ({n} of the free-space mask)")


def _check_window_grid(world_dir: Path, windows: list[int], n_cameras: int, truncate: bool) -> list[int]:
    """The authors' window starts ``1:10:(n_cameras-32)`` absent from ``windows`` after the last present one
    (returned when ``truncate``, else SourceDataError); absent between present ones: always SourceDataError.
    Present starts off that grid are not checked (nothing to compare them with)."""
    grid = list(range(1, n_cameras - AUTHORS_WINDOW + 1, AUTHORS_WINDOW_STRIDE))
    present = set(windows)
    on_grid = all((i - 1) % AUTHORS_WINDOW_STRIDE == 0 for i in windows)
    if on_grid:
        gap = [i for i in grid if i < max(windows) and i not in present]
        if gap:
            raise SourceDataError(f"{world_dir / 'map_global' / f'map_{gap[0]}_1.jpg'}: missing (window {gap[0]} lies "
                                  f"between windows {sorted(present)}; the authors' starts are 1, 11, 21, ...)")
    missing = [i for i in grid if i > max(windows)]
    if missing and not truncate:
        raise SourceDataError(
            f"{world_dir / 'map_global'}: {n_cameras} camera frames, so the authors' windows run to start "
            f"{grid[-1]}, but the last window present starts at {max(windows)}: window(s) starting at "
            f"{', '.join(map(str, missing))} are missing (map_<i>_1..32.jpg in map_global and map_global_local). "
            f"An incomplete release? Pass truncate=True (data.truncate=true) to end the episode where the maps do")
    return missing


def find_pose_file(release_root: str | os.PathLike, world: int) -> Path:
    """The pose table of maze world N in a release: the first of ``pose/poseWorld<N>.mat``,
    ``matlab/preprocess/pose/poseWorld<N>.mat``, ``record/rec_world<N>.txt`` that exists."""
    root = Path(release_root)
    cands = [root / "pose" / f"poseWorld{world}.mat", root / "matlab" / "preprocess" / "pose" / f"poseWorld{world}.mat",
             root / "record" / f"rec_world{world}.txt"]
    for c in cands:
        if c.is_file():
            return c
    raise SourceDataError(f"{root}: no pose file for world {world} (looked for {', '.join(str(c) for c in cands)})")


def read_authors_world(world_dir: str | os.PathLike, pose_path: str | os.PathLike, *, episode_id: str,
                       split: str, image_size: tuple[int, int] = (120, 160), map_size: int = 32,
                       map_extent_m: float = 15.36, truncate: bool = False) -> Episode:
    """Read one world folder of the release into an Episode (see the module docstring for every conversion).

    image_size: stored frame size (H, W) (area-resized); map_size, map_extent_m: our map geometry (the
    "authors" preset is 32 cells over 15.36 m); truncate: accept windows missing at the end (the episode ends
    where the maps do). Raises SourceDataError naming the file on bad input, before the frames are decoded (only
    duplicate current-frame maps that are not byte-identical are decoded, to compare them).
    """
    world_dir = Path(world_dir)
    cams = _scan(world_dir / "camera_wd", _CAMERA_RE)
    local = _scan(world_dir / "map_global_local", _MAP_RE)
    accum = _scan(world_dir / "map_global", _MAP_RE)
    if not cams:
        raise SourceDataError(f"{world_dir / 'camera_wd'}: no camera_<f>.jpg frames")
    if not local:
        raise SourceDataError(f"{world_dir / 'map_global_local'}: no map_<i>_<k>.jpg current-frame maps")
    # current-frame map per frame (same f from several windows: identical files; take the earliest window)
    local_of: dict[int, Path] = {}
    for (i, k), p in sorted(local.items()):
        local_of.setdefault(i + k - 1, p)
    last = max(local_of)
    frames = sorted(f for (f,) in cams)
    for f in range(1, last + 1):
        if (f,) not in cams:
            raise SourceDataError(f"{world_dir / 'camera_wd' / f'camera_{f}.jpg'}: missing (frames 1..{last} have "
                                  f"maps, so every one needs a camera frame)")
        if f not in local_of:
            raise SourceDataError(f"{world_dir / 'map_global_local'}: no current-frame map for frame {f} "
                                  f"(map_<i>_<k>.jpg with i+k-1 = {f})")
    trailing = [f for f in frames if f > last]
    if trailing:
        log.warning("%s: %d camera frames after frame %d have no maps and are not in the episode",
                    world_dir, len(trailing), last)
    T = last
    # windows: complete 32-step map_global windows
    starts = sorted({i for (i, k) in accum})
    windows = []
    for i in starts:
        if i + AUTHORS_WINDOW - 1 > T:
            raise SourceDataError(f"{world_dir / 'map_global'}: window starting at frame {i} runs past frame {T}, "
                                  f"the last frame with a current-frame map")
        missing = [k for k in range(1, AUTHORS_WINDOW + 1) if (i, k) not in accum]
        if missing:
            raise SourceDataError(f"{world_dir / 'map_global' / f'map_{i}_{missing[0]}.jpg'}: missing "
                                  f"(window {i} must have all {AUTHORS_WINDOW} accumulated maps)")
        windows.append(i)
    if not windows:
        raise SourceDataError(f"{world_dir / 'map_global'}: no accumulated map_<i>_<k>.jpg windows")
    missing_windows = _check_window_grid(world_dir, windows, max(frames), bool(truncate))
    covered = set()
    for i in windows:
        covered.update(range(i, i + AUTHORS_WINDOW))
    uncovered = [f for f in range(1, T + 1) if f not in covered]
    if uncovered:
        raise SourceDataError(f"{world_dir / 'map_global'}: frame {uncovered[0]} is in no accumulated window")
    table = load_pose_table(pose_path)
    pose_path = Path(pose_path)
    if table.shape[0] < T:
        raise SourceDataError(f"{pose_path}: {table.shape[0]} pose rows but {T} frames in {world_dir}")
    idx = table[:T, 0].astype(np.int64)
    if not np.array_equal(idx, np.arange(1, T + 1)):
        bad = int(np.nonzero(idx != np.arange(1, T + 1))[0][0])
        raise SourceDataError(f"{pose_path}: row {bad + 1} has frame index {idx[bad]}, expected {bad + 1}")
    _check_duplicate_local_maps({key: p for key, p in local.items() if key[0] + key[1] - 1 <= T})

    where = lambda p: str(p)  # noqa: E731
    frames_arr = np.stack([read_rgb(cams[(f,)], image_size) for f in range(1, T + 1)])
    local_map = np.stack([authors_map_to_free(read_gray(local_of[f]), map_size, map_extent_m, where(local_of[f]))
                          for f in range(1, T + 1)])
    window_accum = np.stack([
        np.stack([authors_map_to_free(read_gray(accum[(i, k)]), map_size, map_extent_m, where(accum[(i, k)]))
                  for k in range(1, AUTHORS_WINDOW + 1)]) for i in windows])
    accum_map = np.empty_like(local_map)
    for f in range(1, T + 1):
        w = next(n for n, i in enumerate(windows) if i <= f < i + AUTHORS_WINDOW)
        accum_map[f - 1] = window_accum[w, f - windows[w]]
    pose = body_to_agent_pose(table[:T])
    delta = geometry.deltas_from_poses(pose)
    arrays = {
        "frames": frames_arr, "pose": pose, "delta": delta, "delta_measured": delta.copy(),
        "pose_measured": pose.copy(), "local_map": local_map, "accum_map": accum_map,
        "window_starts": np.asarray([i - 1 for i in windows], dtype=np.int32), "window_accum": window_accum,
    }
    meta = {
        "episode_id": episode_id, "split": split,
        "world": {"name": world_dir.name, "kind": "authors_release"},
        "sensor": {"image_size": [int(image_size[0]), int(image_size[1])], "hfov_deg": AUTHORS_HFOV_DEG,
                   "map_size": int(map_size), "map_extent_m": float(map_extent_m),
                   "accum_window": AUTHORS_WINDOW},
        "source": {"kind": "authors", "world_dir": str(world_dir), "pose_file": str(pose_path),
                   "frames": [1, T], "unmapped_trailing_frames": len(trailing),
                   "unused_pose_rows": int(table.shape[0] - T),
                   "accum_map": "map_global of the earliest window holding the frame",
                   "pose": "body (x, y), heading yaw + pi"},
    }
    if missing_windows:
        meta["source"]["truncated"] = {"missing_window_starts": missing_windows, "last_frame": T,
                                       "camera_frames": max(frames)}
        log.warning("%s: truncated at frame %d (truncate=True): windows %s are missing", world_dir, T,
                    missing_windows)
    return Episode(arrays, meta)


def convert_authors_release(release_root: str | os.PathLike, out_root: str | os.PathLike,
                            splits: dict[str, list[int]], *, image_size: tuple[int, int] = (120, 160),
                            map_size: int = 32, map_extent_m: float = 15.36, truncate: bool = False) -> Path:
    """Convert maze worlds of a release (``<release_root>/Data/world<N>``) into an esm_lit dataset root.

    splits: {split name: [world numbers]}; a world may be in one split only. Episodes are ``world<N>`` under
    ``<out_root>/<split>/``; finished ones with the same parameters are skipped. Every world folder and pose file
    is checked to exist before any conversion starts. truncate: see ``read_authors_world`` (recorded in the
    conversion parameters only when set).
    """
    root = Path(release_root)
    if not isinstance(truncate, bool):
        raise ValueError(f"truncate must be true or false, got {truncate!r}")
    params = {"image_size": [int(image_size[0]), int(image_size[1])], "map_size": int(map_size),
              "map_extent_m": float(map_extent_m)}
    if truncate:
        params["truncate"] = True
    jobs = []
    for split, worlds in splits.items():
        for n in worlds:
            wdir = root / "Data" / f"world{int(n)}"
            if not wdir.is_dir():
                raise SourceDataError(f"{wdir}: missing world folder (split {split!r} lists world {n})")
            pose = find_pose_file(root, int(n))
            eid = f"world{int(n)}"

            def make(wdir=wdir, pose=pose, eid=eid, split=split):
                return read_authors_world(wdir, pose, episode_id=eid, split=split, **params)

            jobs.append(ConversionJob(split=split, episode_id=eid, world=eid, make=make))
    if not jobs:
        raise SourceDataError(f"{root}: no worlds listed in splits {splits}")
    return build_dataset(out_root, jobs, params, source="authors")
