"""2D3DS folders (Stanford 2D-3D-Semantics perspective images) -> esm_lit episodes.

Layout (one area, as 2D3DS publishes it; paths and depth encoding in twod3ds_layout.py)::

    area_N/data/rgb/camera_<uuid>_<room>_frame_<j>_domain_rgb.png
    area_N/data/depth/camera_<uuid>_<room>_frame_<j>_domain_depth.png   16-bit, 1/512 m, 65535 = missing
    area_N/data/pose/camera_<uuid>_<room>_frame_<j>_domain_pose.json   one per image, its own intrinsics
    area_N/sequences/<name>.txt    optional: one trajectory, a frame stem ``camera_<uuid>_<room>_frame_<j>`` per
                                   line (blank lines and lines starting with '#' are ignored)

Trajectories: the area's sequence files when it has any; else (2D3DS ships none) one trajectory per camera
location (uuid), its images in frame-index order (``camera_trajectories``), which is logged and noted in
``meta['source']['order']``.

Pose JSON keys used: ``camera_rt_matrix`` (3x4 [R|t], world -> camera: X_cam = R X_world + t; camera x right,
y down, looking along +z), ``camera_k_matrix`` (3x3 pinhole ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``, fx, fy > 0,
pixel (row i, col j) centred at (j + 0.5, i + 0.5) as in 2D3DS: cx = cy = 540 = W / 2 on its 1080 px images),
``camera_location`` (finite, must equal -R^T t within 5 cm), ``field_of_view_rads`` (horizontal, in (0, pi), per
image); ``final_camera_rotation`` must be present (not used). World z is up.

Conversions (geometry.py conventions):

* pose = (C_x, C_y, heading) with C the camera centre and heading the optical axis ``R^T e_z`` projected on the
  floor plane (pitch and roll do not change it); delta = ``geometry.deltas_from_poses``.
* RGB area-resized to ``image_size``; depth z-depth in metres (NaN = missing) nearest-resized and stored.
* GT maps: each depth image becomes a laser-like scan (realdata/depth_scan.py: obstacle points whose height lies
  in ``band_m`` relative to the camera, nearest per bearing bin), and the scans give local_map / accum_map /
  window_accum through sim/gt.py, as the simulator's laser GT. The bins span the widest ``field_of_view_rads`` of
  the trajectory; each image is back-projected with its own K, so bins outside a narrower image's view are NaN
  (nothing seen). ``meta['source']['hfov_rads']`` = [narrowest, widest] when the views differ.

A sequence file is valid when it is text, every stem is unique and names a file inside the area (no path
separators), frame numbers of one camera uuid strictly increase, and every stem has all three modalities;
otherwise SourceDataError names the file (and line) before any image is decoded. Pose JSON values are checked
field by field (SourceDataError naming the file and the field).
"""
from __future__ import annotations

import json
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
from esm_lit.realdata.depth_scan import depth_to_scan, maps_from_scans
from esm_lit.realdata.io import read_png16, read_rgb
from esm_lit.realdata.twod3ds_layout import DEPTH_MISSING, DEPTH_SCALE, MODALITIES, modality_path
from esm_lit.source_data import SourceDataError, read_text_file

POSE_KEYS = ("camera_rt_matrix", "camera_k_matrix", "camera_location", "final_camera_rotation",
             "field_of_view_rads")
_STEM_RE = re.compile(r"^camera_(?P<uuid>[^_]+)_(?P<room>.+)_frame_(?P<frame>\d+)$")
_POSE_SUFFIX = "_domain_pose.json"

log = logging.getLogger(__name__)


def read_sequence(path: str | os.PathLike) -> list[str]:
    """Frame stems of a sequence file, checked (unique, per-camera increasing frame numbers, well formed)."""
    path = Path(path)
    if not path.is_file():
        raise SourceDataError(f"{path}: missing sequence file")
    stems: list[str] = []
    last: dict[str, int] = {}
    seen: set[str] = set()
    for n, line in enumerate(read_text_file(path, "sequence file").splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if "/" in s or "\\" in s:
            raise SourceDataError(f"{path}: line {n} {s!r} leaves the area folder (a frame stem is a file name "
                                  f"camera_<uuid>_<room>_frame_<j>, without path separators)")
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
    Rt = _array(d, "camera_rt_matrix", (3, 4), path)
    K = _array(d, "camera_k_matrix", (3, 3), path)
    loc = _array(d, "camera_location", (3,), path, flatten=True)
    hfov = _array(d, "field_of_view_rads", (), path)
    hfov = float(hfov)
    if not 0.0 < hfov < math.pi:
        raise SourceDataError(f"{path}: field_of_view_rads {hfov} must be an angle in (0, pi) rad")
    pinhole = (K[0, 0] > 0 and K[1, 1] > 0 and K[1, 0] == 0 and K[2, 0] == 0 and K[2, 1] == 0
               and abs(K[2, 2] - 1.0) <= 1e-9)
    if not pinhole:
        raise SourceDataError(f"{path}: camera_k_matrix {K.tolist()} is not a pinhole matrix [[fx, s, cx], "
                              f"[0, fy, cy], [0, 0, 1]] with fx, fy > 0 (singular or malformed)")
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


def _array(d: dict, key: str, shape: tuple[int, ...], path: Path, flatten: bool = False) -> np.ndarray:
    """``d[key]`` as a finite float64 array of ``shape`` (any nesting of as many numbers when ``flatten``);
    SourceDataError naming the file and the field."""
    try:
        a = np.asarray(d[key], dtype=np.float64)
    except (ValueError, TypeError):
        raise SourceDataError(f"{path}: {key} is not numbers: {d[key]!r}") from None
    if flatten and a.size == int(np.prod(shape)):
        a = a.reshape(shape)
    if a.shape != shape:
        want = "a number" if shape == () else "x".join(map(str, shape))
        raise SourceDataError(f"{path}: {key} must be {want}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise SourceDataError(f"{path}: {key} has non-finite values: {a.tolist()}")
    return a


def camera_trajectories(area_dir: str | os.PathLike) -> dict[str, list[str]]:
    """An area without sequence files: {camera uuid: frame stems in frame-index order}, one per camera location
    with at least 2 images (from ``data/pose/*_domain_pose.json``; single-image cameras are logged and left out).
    SourceDataError when two images name the same camera and frame number, or no camera has 2 images."""
    area_dir = Path(area_dir)
    pose_dir = area_dir / "data" / "pose"
    if not pose_dir.is_dir():
        raise SourceDataError(f"{pose_dir}: missing folder (an area has data/{{rgb,depth,pose}}/)")
    frames: dict[str, dict[int, str]] = {}
    ignored = 0
    for p in sorted(pose_dir.iterdir()):
        m = _STEM_RE.match(p.name[:-len(_POSE_SUFFIX)]) if p.name.endswith(_POSE_SUFFIX) else None
        if m is None:
            ignored += 1
            continue
        stem, uuid, j = m.group(0), m.group("uuid"), int(m.group("frame"))
        cam = frames.setdefault(uuid, {})
        if j in cam:
            raise SourceDataError(f"{modality_path(area_dir, cam[j], 'pose')} and {p}: two images of camera {uuid} "
                                  f"have frame number {j}")
        cam[j] = stem
    if ignored:
        log.info("%s: %d files that are not camera_<uuid>_<room>_frame_<j>%s ignored", pose_dir, ignored,
                 _POSE_SUFFIX)
    single = sorted(u for u, c in frames.items() if len(c) < 2)
    if single:
        log.warning("%s: %d camera(s) with a single image left out (a trajectory needs 2 frames): %s", area_dir,
                    len(single), single)
    out = {u: [c[j] for j in sorted(c)] for u, c in sorted(frames.items()) if len(c) >= 2}
    if not out:
        raise SourceDataError(f"{pose_dir}: no camera with 2 or more *{_POSE_SUFFIX} images (and no sequence files "
                              f"in {area_dir / 'sequences'})")
    return out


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
    source = {"kind": "twod3ds", "area_dir": str(area_dir), "sequence": str(sequence)}
    return read_twod3ds_frames(area_dir, stems, f"listed in {sequence}", source, episode_id=episode_id, split=split,
                               image_size=image_size, map_size=map_size, map_extent_m=map_extent_m,
                               accum_window=accum_window, window_stride=window_stride, band_m=band_m, n_rays=n_rays,
                               max_range=max_range, supersample=supersample)


def read_twod3ds_camera(area_dir: str | os.PathLike, camera_uuid: str, *, episode_id: str, split: str,
                        stems: list[str] | None = None, **params) -> Episode:
    """The images of one camera location of an area without sequence files, in frame-index order, as an Episode.
    stems: that camera's ``camera_trajectories`` entry (listed again when None); params: those of
    ``read_twod3ds_sequence``."""
    area_dir = Path(area_dir)
    if stems is None:
        traj = camera_trajectories(area_dir)
        if camera_uuid not in traj:
            raise SourceDataError(f"{area_dir / 'data' / 'pose'}: no camera {camera_uuid!r} with 2 or more images")
        stems = traj[camera_uuid]
    source = {"kind": "twod3ds", "area_dir": str(area_dir), "sequence": None, "camera_uuid": camera_uuid,
              "order": "frame index of one camera location (no sequence file)"}
    return read_twod3ds_frames(area_dir, list(stems), f"of camera {camera_uuid}", source,
                               episode_id=episode_id, split=split, **params)


def read_twod3ds_frames(area_dir: Path, stems: list[str], listed: str, source: dict, *, episode_id: str,
                        split: str, image_size: tuple[int, int] = (120, 160), map_size: int = 32,
                        map_extent_m: float = 7.68, accum_window: int = 32, window_stride: int = 10,
                        band_m: tuple[float, float] = (-1.0, 0.3), n_rays: int = 181, max_range: float = 8.0,
                        supersample: int = 8) -> Episode:
    """Frames ``stems`` (trajectory order) of an area into an Episode; ``listed`` says where the stems come from
    (in error messages), ``source`` starts ``meta['source']``. Params as ``read_twod3ds_sequence``."""
    for stem in stems:                               # every file exists before any decoding
        for mod in MODALITIES:
            p = modality_path(area_dir, stem, mod)
            if not p.is_file():
                raise SourceDataError(f"{p}: missing ({mod} of frame {stem} {listed})")
    cams = [read_pose_json(modality_path(area_dir, s, "pose")) for s in stems]
    fovs = [c["hfov"] for c in cams]
    same_fov = all(abs(f - fovs[0]) <= 1e-6 for f in fovs)
    hfov = fovs[0] if same_fov else max(fovs)        # the bins span the widest view; each image keeps its own K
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
        "source": {**source, "stems": stems[:1] + stems[-1:], "n_frames": T},
    }
    if not same_fov:
        meta["source"]["hfov_rads"] = [min(fovs), hfov]
    return Episode(arrays, meta)


def convert_twod3ds(root: str | os.PathLike, out_root: str | os.PathLike, splits: dict[str, list[str]],
                    **params) -> Path:
    """Convert the trajectories of areas into an esm_lit dataset root: ``<root>/<area>/sequences/*.txt`` when the
    area has sequence files (episodes ``<area>_<sequence name>``), else one per camera location in frame-index
    order (``camera_trajectories``; episodes ``<area>_camera_<uuid>``; logged).

    splits: {split: [area folder names]} (the paper: train area_1, 2, 3, 4, 6; test area 5); params: keyword
    arguments of ``read_twod3ds_sequence``. Finished episodes are skipped. Every area folder, sequence file and
    camera listing is checked before any conversion starts.
    """
    root = Path(root)
    jobs = []
    for split, areas in splits.items():
        for area in areas:
            adir = root / str(area)
            if not adir.is_dir():
                raise SourceDataError(f"{adir}: missing area folder (split {split!r} lists {area!r})")
            seqs = sorted((adir / "sequences").glob("*.txt"))
            if not seqs:
                cams = camera_trajectories(adir)
                log.info("%s: no sequence files; one trajectory per camera location (%d), frames in frame-index "
                         "order", adir, len(cams))
                for uuid, stems in cams.items():
                    eid = f"{adir.name}_camera_{uuid}"

                    def make_cam(adir=adir, uuid=uuid, stems=stems, eid=eid, split=split):
                        return read_twod3ds_camera(adir, uuid, episode_id=eid, split=split, stems=stems, **params)

                    jobs.append(ConversionJob(split=split, episode_id=eid, world=adir.name, make=make_cam))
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
