"""``esm-lit generate``: simulator episodes with exact laser ground truth, written in the episode format v1.

    esm-lit generate dataset=quick out_dir=data/quick workers=2
    esm-lit generate --help                       # the composed config, its keys and the dataset presets

Per episode: a pre-planned trajectory (sim.trajectory; or rows of a record file, ``dataset.trajectory.record``)
-> measured egomotion (sim.noise) -> camera frames and
decal labels (sim.render, in batches of ``batch_size`` poses) -> laser scans (sim.laser) -> current, accumulated,
fixed-start-window and world-frame free-space maps (sim.gt) and the layout occupancy (sim.occupancy).
Re-running skips complete episodes generated with the same settings and rebuilds missing, broken or stale ones.
Splits are by world (a world's episodes all go to its split); the manifest records worlds, seeds, settings.
World names are sim.presets names or ``sdf:<path>`` (a Gazebo SDF file, sim/sdf.py; split "train" unless
``dataset.splits`` says otherwise). ``layout=twod3ds`` also writes every episode in the 2D3DS folder layout
(episodes/twod3ds_layout.py).

Safety: a run holds an flock on ``out_dir`` (a second generator on the same folder waits for it), removes the
temporary folders that a killed run left (``.tmp-*``/``.old-*``, format.remove_stale), refuses to start when the
disk cannot hold even the episodes' frames and maps, and reports a full disk, or a worker process that cannot
start, in one line (exit 1) keeping every finished episode; a re-run finishes the rest.
"""
from __future__ import annotations

import errno
import functools
import hashlib
import json
import multiprocessing as mp
import os
import re
import shutil
import sys
import time
import zlib
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from esm_lit.atomic import temp_files
from esm_lit.episodes.format import (FORMAT_VERSION, Episode, _dir_lock, is_complete, read_meta, remove_stale,
                                     write_episode)
from esm_lit.episodes.manifest import MANIFEST, check_name, write_manifest

SPLITS = ("train", "val", "test")


# ----------------------------------------------------------------------------------------------------------------
# Worlds
# ----------------------------------------------------------------------------------------------------------------
SDF_PREFIX = "sdf:"


def _stamp(path: str | Path) -> tuple[int, int] | None:
    """(mtime_ns, size) of a file (None when absent): in-process caches of file-backed inputs key on it."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size


def world_stamp(name: str) -> tuple[int, int] | None:
    return _stamp(Path(name[len(SDF_PREFIX):]).expanduser()) if name.startswith(SDF_PREFIX) else None


def get_world(name: str):
    """The World called ``name`` (a sim.presets name, or ``sdf:<path>`` for a Gazebo SDF world file); ValueError
    naming ``dataset.worlds`` for an unknown name or an unreadable SDF file. Cached per process (SDF files by
    their modification stamp)."""
    return _get_world(name, world_stamp(name))


@functools.lru_cache(maxsize=8)
def _get_world(name: str, stamp: tuple[int, int] | None):
    from esm_lit.sim import presets
    if name.startswith(SDF_PREFIX):
        from esm_lit.sim.sdf import load_sdf_world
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
    from esm_lit.sim import presets
    if name in overrides:
        return overrides[name]
    return "train" if name.startswith(SDF_PREFIX) else presets.world_split(name)


# ----------------------------------------------------------------------------------------------------------------
# One episode
# ----------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EpisodeJob:
    episode_id: str
    world: str
    split: str
    seed: int
    steps: int
    loop_closure: bool
    folder: str
    index: int = 0                 # episode index within its world (record rows, 2D3DS camera id)
    world_folder: str = ""         # filesystem-safe world name (2D3DS area folder)


def episode_seed(base: int, world: str, index: int) -> int:
    """Seed of episode ``index`` of ``world``: stable across runs, machines and worker counts."""
    return int(np.random.SeedSequence([base, zlib.crc32(world.encode()), index]).generate_state(1)[0])


def settings_hash(d: Any) -> str:
    """Hash of the dataset settings that shape an episode (an episode made with other settings is stale); with a
    record file, of its contents too."""
    keep = {k: d[k] for k in ("sensor", "laser", "maps", "trajectory", "noise")}
    rec = d["trajectory"].get("record")
    if rec is not None:
        keep["record_crc32"] = _file_crc32(str(rec))
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


def _file_crc32(path: str) -> int:
    try:
        return zlib.crc32(Path(path).read_bytes())
    except OSError as e:
        raise ValueError(f"dataset.trajectory.record: cannot read {path!r} ({e.strerror or e})") from None


class WorldTools:
    """Per-world renderer, laser and planner, built once per process and world."""

    def __init__(self, name: str, d: Any, loop_closure: bool, stamp: tuple[int, int] | None = None) -> None:
        from esm_lit.sim.laser import Laser
        from esm_lit.sim.render import Renderer
        from esm_lit.config.generate import planner_kwargs
        from esm_lit.sim.trajectory import Planner, TrajectorySpec
        self.world = _get_world(name, stamp)
        s, la, tr = d["sensor"], d["laser"], d["trajectory"]
        self.renderer = Renderer(self.world, width=s["image_size"][1], height=s["image_size"][0],
                                 hfov_deg=s["hfov_deg"], camera_height=s["camera_height"])
        self.laser = Laser(self.world, laser_spec(d))
        rec = tr.get("record")
        self.record = None if rec is None else _record(str(rec), _stamp(str(rec)))
        self.planner = None
        if self.record is None:
            rs = bool(tr.get("random_start")) and not loop_closure
            self.planner = Planner(self.world, TrajectorySpec(return_home=loop_closure, random_start=rs,
                                                              **planner_kwargs(tr)))

    def trajectory(self, job: "EpisodeJob", rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(poses (T, 3), delta (T, 3)): planned, or record rows [index*steps, (index+1)*steps)."""
        if self.record is None:
            return self.planner.plan(job.steps, rng)
        from esm_lit import geometry
        poses = self.record[job.index * job.steps:(job.index + 1) * job.steps].copy()
        return poses, geometry.deltas_from_poses(poses)


@functools.lru_cache(maxsize=2)
def _record(path: str, stamp: tuple[int, int] | None) -> np.ndarray:
    from esm_lit.config.generate import record_poses
    return record_poses(path)


def laser_spec(d: Any):
    from esm_lit.sim.laser import LaserSpec
    la = d["laser"]
    fov = la["fov_deg"] if la["fov_deg"] is not None else d["sensor"]["hfov_deg"]
    return LaserSpec(fov_deg=float(fov), n_rays=int(la["n_rays"]), max_range=float(la["max_range"]),
                     height=float(la["height"]), full_circle=bool(la["full_circle"]))


@functools.lru_cache(maxsize=4)
def _tools(name: str, d_json: str, loop_closure: bool, stamps: tuple) -> WorldTools:
    return WorldTools(name, json.loads(d_json), loop_closure, stamps[0])


def make_episode(job: EpisodeJob, d: dict, batch_size: int = 256, twod3ds_out: str | None = None) -> Episode:
    """Generate one episode (arrays + meta) from the plain-dict dataset settings ``d``; with ``twod3ds_out`` (the
    dataset root) also write it in the 2D3DS layout there (episodes/twod3ds_layout.py) and name it in the meta."""
    from esm_lit.config.generate import map_geometry
    from esm_lit.sim import gt
    from esm_lit.sim.noise import NoiseSpec, measure_egomotion, measured_poses
    from esm_lit.sim.occupancy import grid_frame, occupancy_grid

    rec = d["trajectory"].get("record")
    stamps = (world_stamp(job.world), None if rec is None else _stamp(str(rec)))
    tools = _tools(job.world, json.dumps(d, sort_keys=True), job.loop_closure, stamps)
    world = tools.world
    rng = np.random.default_rng(job.seed)
    poses, delta = tools.trajectory(job, rng)
    noise = NoiseSpec(**d["noise"])
    delta_m = measure_egomotion(delta, rng, noise)
    pose_m = measured_poses(delta_m, poses[0])
    T = poses.shape[0]
    H, W = d["sensor"]["image_size"]
    frames = np.empty((T, H, W, 3), np.uint8)
    depth = np.empty((T, H, W), np.float32)
    label = np.empty(T, np.int16)
    for a in range(0, T, batch_size):
        f = tools.renderer.render_full(poses[a:a + batch_size])
        frames[a:a + batch_size], depth[a:a + batch_size] = f.rgb, f.depth
        label[a:a + batch_size] = f.decal
    ranges, hits = tools.laser.scan(poses)
    polys = gt.scan_polygons(poses, tools.laser.angles, ranges, hits)
    m = d["maps"]
    size, extent = map_geometry(_Obj(m))
    ss, k = int(m["supersample"]), int(m["accum_window"])
    steps = np.arange(T)
    local = gt.egocentric_maps(polys, poses, gt.sliding_windows(T, 1), steps, size, extent, ss)
    accum = gt.egocentric_maps(polys, poses, gt.sliding_windows(T, k), steps, size, extent, ss)
    arrays = {"frames": frames, "pose": poses, "delta": delta, "delta_measured": delta_m, "pose_measured": pose_m,
              "local_map": gt.to_uint8(local), "accum_map": gt.to_uint8(accum), "place_label": label}
    if m["window_stride"] > 0 and T >= k:
        starts = np.arange(0, T - k + 1, int(m["window_stride"]), dtype=np.int32)
        win, tgt = gt.fixed_start_windows(starts, k)
        wa = gt.egocentric_maps(polys, poses, win, tgt, size, extent, ss).reshape(len(starts), k, size, size)
        arrays["window_starts"], arrays["window_accum"] = starts, gt.to_uint8(wa)
    cell = float(m["global_cell_m"])
    shape, origin = grid_frame(world, cell, float(m["global_margin_m"]))
    every = int(m.get("global_every") or 0)
    steps_seen = sorted({min(int(t), T) for t in (m.get("global_steps") or [])}
                        | (set(range(every, T + 1, every)) if every > 0 else set()))
    # one pass for the snapshots and the whole episode (= the snapshot of step T)
    seen = gt.to_uint8(gt.world_free_map(polys, origin, shape, cell, int(m["global_supersample"]),
                                         steps=sorted(set(steps_seen) | {T})))
    arrays["global_free"] = seen[-1]
    if steps_seen:
        arrays["global_free_steps"] = np.asarray(steps_seen, np.int32)
        arrays["global_free_at"] = seen[:len(steps_seen)]
    occ = occupancy_grid(world, cell, float(m["global_margin_m"]), laser_only=True, min_height=tools.laser.spec.height,
                         supersample=int(m["global_supersample"]))
    arrays["occupancy"] = occ.grid
    if d["sensor"]["store_depth"]:
        arrays["depth"] = depth.astype(np.float16)
    if d["laser"]["store_ranges"]:
        arrays["scan_ranges"] = ranges.astype(np.float32)
    spec = tools.laser.spec
    meta = {
        "episode_id": job.episode_id, "split": job.split, "seed": job.seed,
        "world": {"name": world.name, "kind": world.kind, "fingerprint": world.fingerprint(),
                  "loop_closure": job.loop_closure},
        "sensor": {"image_size": [H, W], "hfov_deg": d["sensor"]["hfov_deg"],
                   "camera_height": d["sensor"]["camera_height"], "map_size": size, "map_extent_m": extent,
                   "accum_window": k, "supersample": ss,
                   "laser": {"fov_deg": spec.fov_deg, "n_rays": spec.n_rays, "max_range": spec.max_range,
                             "height": spec.height, "full_circle": spec.full_circle,
                             "angles_rad": [float(spec.angles[0]), float(spec.angles[-1])]}},
        "global_map": {"origin": [float(origin[0]), float(origin[1])], "cell_m": cell},
        "noise": dict(d["noise"]),
        "source": {"generator": "esm_lit.episodes.generate", "settings_hash": settings_hash(d)},
    }
    if tools.record is not None:
        meta["source"]["record"] = {"path": str(d["trajectory"]["record"]),
                                    "rows": [job.index * job.steps + 1, job.index * job.steps + T]}
    if twod3ds_out is not None:
        from esm_lit.episodes import twod3ds_layout
        seq = twod3ds_layout.export_episode(twod3ds_out, job.world_folder, job.episode_id, job.index, job.split,
                                            frames, depth, poses, tools.renderer.intrinsics,
                                            d["sensor"]["hfov_deg"], d["sensor"]["camera_height"])
        meta["source"]["twod3ds_sequence"] = seq.relative_to(twod3ds_out).as_posix()
    return Episode(arrays, meta)


class _Obj:
    """Attribute view of a dict (map_geometry reads attributes)."""

    def __init__(self, d: dict) -> None:
        self.__dict__.update(d)


class GenerateError(RuntimeError):
    """A run that stopped (full disk, a worker that cannot start); the message is one line for the user."""


#: why this worker process could not start (set by _worker_init, raised by the first job it gets)
_INIT_ERROR: str | None = None


def _worker_init() -> None:
    """Worker setup (one OpenCV / numba thread). Never raises (a raising initializer breaks the pool with the
    child's traceback on stderr); a failure is raised by the worker's first job instead, so it reaches the parent."""
    global _INIT_ERROR
    try:
        import cv2
        import numba
        cv2.setNumThreads(0)
        numba.set_num_threads(1)
    except BaseException as e:  # noqa: BLE001 - reported by _run_job
        _INIT_ERROR = f"{type(e).__name__}: {e}"


def _run_job(args: tuple[EpisodeJob, dict, int, str | None]) -> tuple[str, float]:
    job, d, batch, twod3ds_out = args
    if _INIT_ERROR is not None:
        raise GenerateError(f"a worker process could not start: {_INIT_ERROR}")
    t0 = time.perf_counter()
    try:
        write_episode(make_episode(job, d, batch, twod3ds_out), job.folder)
    except OSError as e:
        if e.filename is None:  # a failed write() names no file: name the episode
            raise OSError(e.errno, e.strerror or str(e), job.folder) from None
        raise
    return job.episode_id, time.perf_counter() - t0


def _run_pool(args: list, workers: int, bar: Any) -> int:
    """Run the jobs in ``workers`` spawned processes; returns how many finished. The first failure cancels the jobs
    not yet started, lets running ones finish (their episodes are kept) and is raised with ``episodes_done`` set;
    a worker that dies or cannot start is a GenerateError, never a respawn loop."""
    ex = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_worker_init)
    futures = []
    try:
        futures = [ex.submit(_run_job, a) for a in args]
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_EXCEPTION)
            bar.update(sum(f.exception() is None for f in finished))
            for f in finished:
                e = f.exception()
                if isinstance(e, BrokenProcessPool):
                    raise GenerateError(f"a worker process died before finishing its episode ({e}); its own "
                                        f"error, if any, is printed above")
                if e is not None:
                    raise e
    except BaseException as e:
        ex.shutdown(wait=True, cancel_futures=True)  # running jobs finish; their episodes are kept
        e.episodes_done = sum(f.done() and not f.cancelled() and f.exception() is None  # type: ignore
                              for f in futures)
        raise
    ex.shutdown(wait=True)
    return len(futures)


def _episode_bytes(d: dict, steps: int) -> int:
    """A lower bound of one episode's size on disk (frames, depth, local/accumulated/window maps, poses, scans)."""
    from esm_lit.config.generate import map_geometry
    H, W = d["sensor"]["image_size"]
    m = d["maps"]
    n, _ = map_geometry(_Obj(m))
    k, stride = int(m["accum_window"]), int(m["window_stride"])
    windows = len(range(0, steps - k + 1, stride)) if stride > 0 and steps >= k else 0
    b = steps * (H * W * 3 + 2 * n * n + 4 * 3 * 8) + windows * k * n * n
    if d["sensor"]["store_depth"]:
        b += steps * H * W * 2
    if d["laser"]["store_ranges"]:
        b += steps * int(d["laser"]["n_rays"]) * 4
    return b


def _check_free_space(out: Path, d: dict, todo: list[EpisodeJob]) -> None:
    """OSError(ENOSPC) naming ``out`` when the disk cannot hold the lower bound of the episodes to write."""
    need = sum(_episode_bytes(d, j.steps) for j in todo)
    free = shutil.disk_usage(out).free
    if need > free:
        raise OSError(errno.ENOSPC, f"not enough free disk space: the {len(todo)} episodes to write need at least "
                                    f"{need / 1e9:.2f} GB, {free / 1e9:.2f} GB free", str(out))


def _remove_stale(out: Path) -> list[Path]:
    """The temporary folders / files that an earlier, killed run left in ``out`` (its split folders, manifest)."""
    removed: list[Path] = []
    for split in SPLITS:
        removed += remove_stale(out / split)
    for p in temp_files(out / MANIFEST):
        p.unlink(missing_ok=True)
        removed.append(p)
    return removed


# ----------------------------------------------------------------------------------------------------------------
# The dataset
# ----------------------------------------------------------------------------------------------------------------
def plan_jobs(cfg: Any) -> tuple[list[EpisodeJob], dict[str, dict]]:
    """All episodes of the dataset (in manifest order) and the manifest's world table. Resolves every world
    (unknown names fail here, before any work)."""
    d = cfg.dataset
    root = Path(str(cfg.out_dir))
    jobs: list[EpisodeJob] = []
    worlds: dict[str, dict] = {}
    overrides: dict[str, str] = {}
    folders: dict[str, str] = {}
    for split in SPLITS:
        for name in d.splits[split]:
            if name in overrides:
                raise ValueError(f"dataset.splits: world {name!r} is in two splits ({overrides[name]}, {split})")
            overrides[name] = split
    for name in overrides:
        if name not in list(d.worlds) + list(d.loop_closure_worlds):
            raise ValueError(f"dataset.splits: {name!r} is not in dataset.worlds or dataset.loop_closure_worlds")
    for names, n_ep, steps, loop in ((d.worlds, d.episodes_per_world, d.steps, False),
                                     (d.loop_closure_worlds, d.loop_closure_episodes, d.loop_closure_steps, True)):
        for name in names:
            if name in worlds:
                raise ValueError(f"dataset.worlds: world {name!r} listed twice")
            w = get_world(name)
            split = world_split(name, overrides)
            seeds = [episode_seed(d.seed, name, i) for i in range(n_ep)]
            worlds[name] = {"split": split, "kind": w.kind, "fingerprint": w.fingerprint(), "loop_closure": loop,
                            "episodes": n_ep, "steps": steps, "seeds": seeds}
            folder = world_folder(name)
            if folder in folders:
                raise ValueError(f"dataset.worlds: {name!r} and {folders[folder]!r} share the folder name "
                                 f"{folder!r}; rename one of them")
            folders[folder] = name
            for i, sd in enumerate(seeds):
                eid = check_name(f"{folder}-{i:03d}", "episode id of", f"dataset.worlds: {name!r}")
                jobs.append(EpisodeJob(eid, name, split, sd, int(steps), loop, str(root / split / eid), i, folder))
    return jobs, worlds


def _safe(name: str) -> str:
    """A world name as a folder-name fragment (seeded names hold ':', ',' and '=')."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


def world_folder(name: str) -> str:
    """The episode-id prefix / 2D3DS area folder of a world: ``sdf_<file stem>`` for SDF worlds, else ``_safe``."""
    if name.startswith(SDF_PREFIX):
        return "sdf_" + _safe(Path(name[len(SDF_PREFIX):]).stem)
    return _safe(name)


def _is_current(job: EpisodeJob, shash: str, fingerprint: str, twod3ds_out: str | None) -> bool:
    """A complete episode made with these settings in this world (and, for layout=twod3ds, exported)."""
    if not is_complete(job.folder):
        return False
    try:
        meta = read_meta(job.folder)
    except Exception:
        return False
    src = meta.get("source", {})
    if src.get("settings_hash") != shash or meta.get("world", {}).get("fingerprint") != fingerprint:
        return False
    if twod3ds_out is None:
        return True
    seq = src.get("twod3ds_sequence")
    return seq is not None and (Path(twod3ds_out) / seq).is_file()


def generate(cfg: Any) -> dict[str, Any]:
    """Run a composed, checked GenerateConfig. Returns {"generated": n, "skipped": n, "manifest": path, ...}."""
    from omegaconf import OmegaConf

    from esm_lit.config.generate import check_config
    check_config(cfg)
    jobs, worlds = plan_jobs(cfg)
    d = OmegaConf.to_container(cfg.dataset, resolve=True)
    shash = settings_hash(d)
    out = Path(str(cfg.out_dir))
    out.mkdir(parents=True, exist_ok=True)
    with _dir_lock(out, blocking=False) as free:
        if not free:
            print(f"esm-lit generate: waiting for the other esm-lit generate writing {out}", file=sys.stderr)
    with _dir_lock(out):
        return _generate_locked(cfg, jobs, worlds, d, shash, out)


def _generate_locked(cfg: Any, jobs: list[EpisodeJob], worlds: dict, d: dict, shash: str, out: Path) -> dict:
    from tqdm import tqdm

    from esm_lit.config.generate import map_geometry
    stale = _remove_stale(out)
    twod3ds_out = str(cfg.out_dir) if cfg.layout == "twod3ds" else None
    todo = [j for j in jobs if not _is_current(j, shash, worlds[j.world]["fingerprint"], twod3ds_out)]
    _check_free_space(out, d, todo)
    t0 = time.perf_counter()
    args = [(j, d, int(cfg.batch_size), twod3ds_out) for j in todo]
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc="episodes", unit="ep",
               disable=not cfg.progress, file=sys.stderr)
    done = 0
    try:
        if cfg.workers > 1 and len(todo) > 1:
            done = _run_pool(args, min(int(cfg.workers), len(todo)), bar)
        else:
            for a in args:
                _run_job(a)
                done += 1
                bar.update(1)
    except (OSError, GenerateError) as e:
        done = getattr(e, "episodes_done", done)
        what = (f"{e.filename}: {e.strerror or e}" if isinstance(e, OSError) and e.filename
                else str(e).splitlines()[0] if str(e) else type(e).__name__)
        if isinstance(e, OSError) and e.errno == errno.ENOSPC:
            what = f"disk full: {what}"
        raise GenerateError(f"{what}; {done} of {len(todo)} episodes to write were finished and are kept "
                            f"(run the same command again to finish)") from None
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    splits = {s: [j.episode_id for j in jobs if j.split == s] for s in SPLITS}
    splits = {s: ids for s, ids in splits.items() if ids}
    size, extent = map_geometry(cfg.dataset.maps)
    manifest = {
        "dataset": d["name"], "created_by": "esm-lit generate", "worlds": worlds, "splits": splits,
        "seed": d["seed"], "settings_hash": shash, "settings": d,
        "sensor": {"image_size": list(d["sensor"]["image_size"]), "hfov_deg": d["sensor"]["hfov_deg"],
                   "map_size": size, "map_extent_m": extent, "accum_window": d["maps"]["accum_window"]},
        "n_episodes": len(jobs), "n_steps": int(sum(j.steps for j in jobs)), "episode_format": FORMAT_VERSION,
    }
    path = write_manifest(cfg.out_dir, manifest)
    if twod3ds_out is not None:
        from esm_lit.episodes.twod3ds_layout import write_splits
        areas = {s: sorted({j.world_folder for j in jobs if j.split == s}) for s in splits}
        write_splits(cfg.out_dir, areas)
    previews = []
    if cfg.preview:
        from esm_lit.episodes.preview import write_split_previews
        previews = write_split_previews(cfg.out_dir)
    return {"generated": len(todo), "skipped": len(jobs) - len(todo), "manifest": str(path),
            "seconds": elapsed, "previews": [str(p) for p in previews], "stale_removed": [str(p) for p in stale]}


# ----------------------------------------------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------------------------------------------
def compose_config(overrides: list[str]):
    """Compose conf/generate.yaml with Hydra overrides (schema-checked). ValueError naming the bad key/preset."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from esm_lit.config.conf_dir import conf_dir
    from esm_lit.config.generate import register_generate_schema
    register_generate_schema()
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            return compose(config_name="generate", overrides=list(overrides))
    except (HydraException, OmegaConfBaseException) as e:
        msg = str(e).strip().splitlines()
        if "dataset" in str(e) and "Could not find" in str(e):
            raise ValueError(f"dataset: unknown preset ({msg[0]}); choose one of {dataset_presets()}") from None
        raise ValueError(f"bad generate config: {' '.join(msg[:3])}") from None
    finally:
        GlobalHydra.instance().clear()


def dataset_presets() -> list[str]:
    from esm_lit.config.conf_dir import conf_dir
    return sorted(p.stem for p in (conf_dir() / "dataset").glob("*.yaml"))


def _help(overrides: list[str]) -> str:
    from omegaconf import OmegaConf
    try:
        cfg = compose_config([o for o in overrides if o not in ("-h", "--help")] or [])
        text = OmegaConf.to_yaml(cfg)
    except ValueError as e:
        text = f"(could not compose: {e})\n"
    return (f"{__doc__}\nDataset presets (dataset=NAME): {', '.join(dataset_presets())}\n"
            f"Keys are documented in src/esm_lit/config/generate.py; the composed config:\n\n{text}")


def main(argv: list[str]) -> int:
    argv = list(argv)
    if any(a in ("-h", "--help") for a in argv):
        print(_help(argv))
        return 0
    try:
        cfg = compose_config(argv)
        out = generate(cfg)
    except ValueError as e:
        print(f"esm-lit generate: {e}", file=sys.stderr)
        return 2
    except GenerateError as e:
        print(f"esm-lit generate: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # e.g. the manifest or a preview on a full disk
        where = f"{e.filename}: " if e.filename else ""
        print(f"esm-lit generate: {where}{e.strerror or e}"
              + (" (disk full; finished episodes are kept, run again to finish)" if e.errno == errno.ENOSPC else ""),
              file=sys.stderr)
        return 1
    if out["stale_removed"]:
        print(f"esm-lit generate: removed {len(out['stale_removed'])} temporary folders left by an interrupted run")
    print(f"esm-lit generate: {out['generated']} episodes generated, {out['skipped']} already complete "
          f"({out['seconds']:.1f} s); manifest {out['manifest']}")
    for p in out["previews"]:
        print(f"preview: {p}")
    return 0
