"""2D3DS-style folders (Stanford 2D-3D-Semantics perspective images) -> esm_lit episodes.

Layout (one area)::

    area_N/data/rgb/camera_<uuid>_<room>_frame_<j>_domain_rgb.png
    area_N/data/depth/camera_<uuid>_<room>_frame_<j>_domain_depth.png   16-bit, 1/512 m, 65535 = missing
    area_N/data/pose/camera_<uuid>_<room>_frame_<j>_domain_pose.json
    area_N/sequences/<name>.txt    one trajectory: a frame stem ``camera_<uuid>_<room>_frame_<j>`` per line
                                   (blank lines and lines starting with '#' are ignored)

Pose JSON keys used: ``camera_rt_matrix`` (3x4 [R|t], world -> camera: X_cam = R X_world + t; camera x right,
y down, looking along +z), ``camera_k_matrix`` (3x3), ``camera_location`` (must equal -R^T t within 5 cm),
``field_of_view_rads`` (horizontal); ``final_camera_rotation`` must be present (not used). World z is up.

Conversions (geometry.py conventions):

* pose = (C_x, C_y, heading) with C the camera centre and heading the optical axis ``R^T e_z`` projected on the
  floor plane (pitch and roll do not change it); delta = ``geometry.deltas_from_poses``.
* RGB area-resized to ``image_size``; depth z-depth in metres (NaN = missing) nearest-resized and stored.
* GT maps: each depth image becomes a laser-like scan (realdata/depth_scan.py: obstacle points whose height lies
  in ``band_m`` relative to the camera, nearest per bearing bin over the horizontal FOV), and the scans give
  local_map / accum_map / window_accum through sim/gt.py, as the simulator's laser GT.

A sequence file is valid when every stem is unique, frame numbers of one camera uuid strictly increase, and every
stem has all three modalities; otherwise SourceDataError names the file (and line) before any image is decoded.
"""
from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import cv2
import numpy as np

from esm_lit import geometry
from esm_lit.episodes.format import Episode
from esm_lit.realdata.depth_scan import depth_to_scan, maps_from_scans
from esm_lit.realdata.io import SourceDataError, read_png16, read_rgb

DEPTH_SCALE = 512.0          # PNG units per metre
DEPTH_MISSING = 65535
POSE_KEYS = ("camera_rt_matrix", "camera_k_matrix", "camera_location", "final_camera_rotation",
             "field_of_view_rads")
_STEM_RE = re.compile(r"^camera_(?P<uuid>[^_]+)_(?P<room>.+)_frame_(?P<frame>\d+)$")
MODALITIES = {"rgb": "png", "depth": "png", "pose": "json"}


def modality_path(area_dir: Path, stem: str, modality: str) -> Path:
    """``area_dir/data/<modality>/<stem>_domain_<modality>.<ext>``."""
    return area_dir / "data" / modality / f"{stem}_domain_{modality}.{MODALITIES[modality]}"


def read_sequence(path: str | os.PathLike) -> list[str]:
    """Frame stems of a sequence file, checked (unique, per-camera increasing frame numbers, well formed)."""
    path = Path(path)
    if not path.is_file():
        raise SourceDataError(f"{path}: missing sequence file")
    stems: list[str] = []
    last: dict[str, int] = {}
    seen: set[str] = set()
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        m = _STEM_RE.match(s)
        if not m:
            raise SourceDataError(f"{path}: line {n} {s!r} is not a frame stem camera_<uuid>_<room>_frame_<j>")
        if s in seen:
            raise SourceDataError(f"{path}: line {n} repeats frame {s!r}")
        uuid, j = m.group("uuid"), int(m.group("frame"))
        if uuid in last and j <= last[uuid]:
            raise SourceDataError(f"{path}: line {n} is not monotonic: frame {j} of camera {uuid} after frame "
                                  f"{last[uuid]}")
        last[uuid] = j
        seen.add(s)
        stems.append(s)
    if len(stems) < 2:
        raise SourceDataError(f"{path}: a trajectory needs at least 2 frames, found {len(stems)}")
    return stems


def read_pose_json(path: Path) -> dict:
    """Camera of one frame: {'R_cw' (3,3) camera->world, 'C' (3,), 'K' (3,3), 'hfov' rad, 'pose' (3,)}."""
    try:
        with open(path) as f:
            d = json.load(f)
    except FileNotFoundError:
        raise SourceDataError(f"{path}: missing") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise SourceDataError(f"{path}: not valid JSON ({e})") from None
    missing = [k for k in POSE_KEYS if k not in d]
    if missing:
        raise SourceDataError(f"{path}: pose JSON lacks {missing}")
    try:
        Rt = np.asarray(d["camera_rt_matrix"], dtype=np.float64)
        K = np.asarray(d["camera_k_matrix"], dtype=np.float64)
        loc = np.asarray(d["camera_location"], dtype=np.float64).reshape(3)
        hfov = float(d["field_of_view_rads"])
    except (ValueError, TypeError) as e:
        raise SourceDataError(f"{path}: malformed pose values ({e})") from None
    if Rt.shape != (3, 4) or K.shape != (3, 3) or not (np.isfinite(Rt).all() and np.isfinite(K).all()):
        raise SourceDataError(f"{path}: camera_rt_matrix must be 3x4 and camera_k_matrix 3x3, finite")
    R, t = Rt[:, :3], Rt[:, 3]
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-4:
        raise SourceDataError(f"{path}: camera_rt_matrix rotation part is not orthonormal")
    C = -R.T @ t
    if np.linalg.norm(C - loc) > 0.05:
        raise SourceDataError(f"{path}: camera_location {loc.tolist()} disagrees with -R^T t = {C.round(3).tolist()} "
                              f"(is camera_rt_matrix world->camera?)")
    axis = R[2]                                     # optical axis (camera +z) in the world
    if math.hypot(axis[0], axis[1]) < 0.1:
        raise SourceDataError(f"{path}: optical axis is (nearly) vertical; no heading on the floor plane")
    heading = math.atan2(axis[1], axis[0])
    return {"R_cw": R.T, "C": C, "K": K, "hfov": hfov, "pose": np.array([C[0], C[1], heading])}


def read_depth_png(path: Path) -> np.ndarray:
    """Depth metres float32 (H, W), NaN where missing; SourceDataError if every pixel is missing."""
    raw = read_png16(path)
    miss = raw == DEPTH_MISSING
    if miss.all():
        raise SourceDataError(f"{path}: every depth pixel is missing (65535)")
    d = raw.astype(np.float32) / DEPTH_SCALE
    d[miss] = np.nan
    return d


def read_twod3ds_sequence(area_dir: str | os.PathLike, sequence: str | os.PathLike, *, episode_id: str,
                          split: str, image_size: tuple[int, int] = (120, 160), map_size: int = 32,
                          map_extent_m: float = 7.68, accum_window: int = 32, window_stride: int = 10,
                          band_m: tuple[float, float] = (-1.0, 0.3), n_rays: int = 181, max_range: float = 8.0,
                          supersample: int = 8) -> Episode:
    """One trajectory of an area into an Episode (module docstring for the conversions).

    band_m: obstacle heights relative to the camera centre (m); n_rays, max_range: the derived scan's bins over
    the horizontal FOV and its range clip (m); window_stride: fixed windows start every this many steps.
    """
    area_dir, sequence = Path(area_dir), Path(sequence)
    stems = read_sequence(sequence)
    for stem in stems:                               # every file exists before any decoding
        for mod in MODALITIES:
            p = modality_path(area_dir, stem, mod)
            if not p.is_file():
                raise SourceDataError(f"{p}: missing ({mod} of frame {stem} listed in {sequence})")
    cams = [read_pose_json(modality_path(area_dir, s, "pose")) for s in stems]
    hfov = cams[0]["hfov"]
    for s, c in zip(stems, cams):
        if abs(c["hfov"] - hfov) > 1e-6:
            raise SourceDataError(f"{modality_path(area_dir, s, 'pose')}: field_of_view_rads {c['hfov']} differs "
                                  f"from the sequence's first frame ({hfov}); one camera per trajectory")
    angles = np.linspace(-hfov / 2, hfov / 2, int(n_rays))
    H, W = int(image_size[0]), int(image_size[1])
    frames = np.empty((len(stems), H, W, 3), np.uint8)
    depth_small = np.empty((len(stems), H, W), np.float16)
    ranges = np.empty((len(stems), angles.size), np.float32)
    for k, (s, c) in enumerate(zip(stems, cams)):
        dpath = modality_path(area_dir, s, "depth")
        d = read_depth_png(dpath)
        rgb = read_rgb(modality_path(area_dir, s, "rgb"))
        if rgb.shape[:2] != d.shape:
            raise SourceDataError(f"{dpath}: depth is {d.shape}, rgb is {rgb.shape[:2]}")
        frames[k] = cv2.resize(rgb, (W, H), interpolation=cv2.INTER_AREA) if rgb.shape[:2] != (H, W) else rgb
        depth_small[k] = cv2.resize(d, (W, H), interpolation=cv2.INTER_NEAREST)
        ranges[k] = depth_to_scan(d, c["K"], c["R_cw"], c["C"], c["pose"][2], angles, band_m, max_range)
    pose = np.stack([c["pose"] for c in cams])
    delta = geometry.deltas_from_poses(pose)
    T = len(stems)
    starts = np.arange(0, T - accum_window + 1, int(window_stride), dtype=np.int32) if T >= accum_window else None
    maps = maps_from_scans(pose, angles, ranges, map_size, map_extent_m, accum_window, starts, supersample)
    arrays = {"frames": frames, "depth": depth_small, "pose": pose, "delta": delta, "delta_measured": delta.copy(),
              "pose_measured": pose.copy(), "scan_ranges": ranges, **maps}
    if starts is not None:
        arrays["window_starts"] = starts
    meta = {
        "episode_id": episode_id, "split": split,
        "world": {"name": area_dir.name, "kind": "twod3ds"},
        "sensor": {"image_size": [H, W], "hfov_deg": math.degrees(hfov), "map_size": int(map_size),
                   "map_extent_m": float(map_extent_m), "accum_window": int(accum_window),
                   "laser": {"fov_deg": math.degrees(hfov), "n_rays": int(n_rays), "max_range": float(max_range),
                             "source": "depth", "band_m": [float(band_m[0]), float(band_m[1])]}},
        "source": {"kind": "twod3ds", "area_dir": str(area_dir), "sequence": str(sequence), "stems": stems[:1]
                   + stems[-1:], "n_frames": T},
    }
    return Episode(arrays, meta)


def convert_twod3ds(root: str | os.PathLike, out_root: str | os.PathLike, splits: dict[str, list[str]],
                    **params) -> Path:
    """Convert the sequences of areas (``<root>/<area>/sequences/*.txt``) into an esm_lit dataset root.

    splits: {split: [area folder names]} (the paper: train area_1, 2, 3, 4, 6; test area 5); params: keyword
    arguments of ``read_twod3ds_sequence``. Episodes are ``<area>_<sequence name>``; finished ones are skipped.
    Every area folder and sequence file is checked before any conversion starts.
    """
    from esm_lit.realdata.cache import ConversionJob, build_dataset

    root = Path(root)
    jobs = []
    for split, areas in splits.items():
        for area in areas:
            adir = root / str(area)
            if not adir.is_dir():
                raise SourceDataError(f"{adir}: missing area folder (split {split!r} lists {area!r})")
            seqs = sorted((adir / "sequences").glob("*.txt"))
            if not seqs:
                raise SourceDataError(f"{adir / 'sequences'}: no <name>.txt sequence files")
            for sq in seqs:
                read_sequence(sq)
                eid = f"{adir.name}_{sq.stem}"

                def make(adir=adir, sq=sq, eid=eid, split=split):
                    return read_twod3ds_sequence(adir, sq, episode_id=eid, split=split, **params)

                jobs.append(ConversionJob(split=split, episode_id=eid, world=adir.name, make=make))
    if not jobs:
        raise SourceDataError(f"{root}: no areas listed in splits {splits}")
    return build_dataset(out_root, jobs, {k: (list(v) if isinstance(v, tuple) else v) for k, v in params.items()},
                         source="twod3ds")
