"""Typed schema of ``esm-lit generate`` (conf/generate.yaml + conf/dataset/*.yaml), stored in Hydra's ConfigStore.

``register_generate_schema()`` stores ``generate_schema`` (GenerateConfig); conf/generate.yaml lists it first in
its defaults, so a misspelt key (``dataset.stpes=10``) or a wrong type fails with the key's name. ``check_config``
then validates values (sizes, fields of view, egomotion limits, output folder) before any work starts.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from esm_lit import geometry as geo


@dataclass
class SensorConfig:
    image_size: List[int] = field(default_factory=lambda: [64, 64])  # camera frame [H, W] pixels
    hfov_deg: float = 90.0                 # camera horizontal field of view, degrees
    camera_height: float = 1.2             # metres above the floor
    store_depth: bool = False              # also store per-pixel depth (float16, metres)


@dataclass
class LaserConfig:
    fov_deg: Optional[float] = None        # null = the camera's hfov (what a frame can show)
    full_circle: bool = False              # 360-degree laser instead
    n_rays: int = 181                      # rays, evenly spaced
    max_range: float = 8.0                 # metres; rays that hit nothing are free up to here
    height: float = 0.3                    # scan plane height (m): boxes taller than this are seen
    store_ranges: bool = False             # also store scan_ranges (T, R) float32


@dataclass
class MapsConfig:
    preset: Optional[str] = "paper"        # geometry.LOCAL_MAP_PRESETS (paper 32 x 7.68 m, authors 32 x 15.36 m)
    size: Optional[int] = None             # cells per side (overrides the preset)
    extent_m: Optional[float] = None       # metres per side (overrides the preset)
    supersample: int = 8                   # sub-cells per cell side for free fractions
    accum_window: int = 32                 # k: accum_map covers the last k steps
    window_stride: int = 32                # fixed-start windows (window_accum) every n steps; 0 = none
    global_cell_m: float = 0.1             # world-frame global_free / occupancy cell (m)
    global_supersample: int = 4            # sub-cells per side for the world-frame maps
    global_margin_m: float = 1.0           # grid margin around the world's bounds (m)
    global_steps: list[int] = field(default_factory=list)  # also store the world map seen in steps [0, t)
    global_every: int = 0                  # ... and at every multiple of this many steps (0 = none)


@dataclass
class TrajectoryConfig:
    max_turn_deg: float = 10.0             # per 0.25 s step, <= 10 (paper)
    max_step_m: float = 0.1                # per step, <= 0.1 m (paper)
    clearance: float = 0.4                 # planning distance from boxes (m)
    robot_radius: float = 0.2              # hard safety distance (m)
    cell: float = 0.1                      # planning grid (m)
    lookahead: float = 0.6                 # pure-pursuit lookahead (m)
    stop_turn_deg: float = 60.0            # turn on the spot beyond this heading error
    min_speed_frac: float = 0.6            # per-leg speed in [min_speed_frac, 1] x max_step_m
    leg_min_m: float = 3.0                 # preferred minimum goal distance (m)
    revisit_prob: float = 0.25             # chance a goal is an earlier place
    random_start: bool = True              # random start cell (loop-closure worlds always use start_pose)
    record: Optional[str] = None           # authors-style record file (rec_*.txt / pose*.mat) replayed instead of
    #                                        planning: episode i of a world uses record rows [i*steps, (i+1)*steps)


@dataclass
class NoiseConfig:
    sigma: float = 0.15                    # relative std of dx, dy, dtheta (Table I: 15 %)
    floor_m: float = 0.0                   # additive std of dx, dy (m)
    floor_deg: float = 0.0                 # additive std of dtheta (degrees)


@dataclass
class SplitOverrides:
    train: List[str] = field(default_factory=list)   # worlds forced into train (else sim.presets.world_split)
    val: List[str] = field(default_factory=list)
    test: List[str] = field(default_factory=list)


@dataclass
class DatasetConfig:
    name: str = "quick"                    # preset name, recorded in the manifest
    worlds: List[str] = field(default_factory=list)               # world names (sim.presets.get_world) or
    #                                                               'sdf:<path>' (a Gazebo SDF world file)
    loop_closure_worlds: List[str] = field(default_factory=list)  # routes that end back at the start
    splits: SplitOverrides = field(default_factory=lambda: SplitOverrides())  # overrides of world_split
    episodes_per_world: int = 2            # episodes per world in ``worlds``
    loop_closure_episodes: int = 1         # episodes per loop-closure world
    steps: int = 256                       # steps per episode (0.25 s each)
    loop_closure_steps: int = 512          # steps per loop-closure episode
    seed: int = 0                          # base seed: episode seeds derive from (seed, world, index)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    laser: LaserConfig = field(default_factory=LaserConfig)
    maps: MapsConfig = field(default_factory=MapsConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)


@dataclass
class GenerateConfig:
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    out_dir: str = MISSING                 # dataset root to write (manifest.json, <split>/<episode>/)
    workers: int = 1                       # worker processes (each renders its episodes in batches)
    batch_size: int = 256                  # poses per render / laser call
    layout: str = "esm"                    # esm: episode format v1; twod3ds: also <out_dir>/twod3ds/<world>/ in the
    #                                        2D3DS folder layout (realdata/twod3ds.py reads it back)
    preview: bool = True                   # write preview_<split>.png per split
    progress: bool = True                  # tqdm progress bar


def register_generate_schema() -> None:
    ConfigStore.instance().store(name="generate_schema", node=GenerateConfig)


def map_geometry(maps: Any) -> tuple[int, float]:
    """(size, extent_m) of the local maps from ``maps.preset`` / ``maps.size`` / ``maps.extent_m``."""
    size, extent = (None, None)
    if maps.preset is not None:
        try:
            size, extent = geo.local_map_preset(maps.preset)
        except ValueError as e:
            raise ValueError(f"dataset.maps.preset: {e}") from None
    size = maps.size if maps.size is not None else size
    extent = maps.extent_m if maps.extent_m is not None else extent
    if size is None or extent is None:
        raise ValueError("dataset.maps: give a preset or both size and extent_m")
    return int(size), float(extent)


#: Output layouts of ``esm-lit generate``.
LAYOUTS = ("esm", "twod3ds")
#: Trajectory keys that are not TrajectorySpec (planner) fields.
_NOT_PLANNER = ("random_start", "record")


def planner_kwargs(tr: Any) -> dict[str, Any]:
    """The TrajectorySpec keyword arguments of a ``dataset.trajectory`` node (or dict)."""
    return {k: tr[k] for k in tr if k not in _NOT_PLANNER}


def record_poses(path: str):
    """(T, 3) agent poses of the ``dataset.trajectory.record`` file; ValueError naming the key for a bad file."""
    from esm_lit.realdata.record_episode import record_poses as read
    try:
        return read(str(path))
    except ValueError as e:                  # SourceDataError names the file
        raise ValueError(f"dataset.trajectory.record: {e}") from None


def _check_record(d: Any) -> None:
    n = record_poses(d.trajectory.record).shape[0]
    for names, n_ep, steps in ((d.worlds, d.episodes_per_world, d.steps),
                               (d.loop_closure_worlds, d.loop_closure_episodes, d.loop_closure_steps)):
        if len(names) and n_ep * steps > n:
            raise ValueError(f"dataset.trajectory.record: {d.trajectory.record} has {n} poses, fewer than "
                             f"{n_ep} episodes x {steps} steps")


def _need(ok: bool, key: str, value: Any, what: str) -> None:
    if not ok:
        raise ValueError(f"{key} must be {what}, got {value!r}")


def check_config(cfg: Any) -> None:
    """Validate values of a composed GenerateConfig; ValueError naming the key. Creates and probes ``out_dir``."""
    from omegaconf import OmegaConf
    if OmegaConf.is_config(cfg) and OmegaConf.is_missing(cfg, "out_dir"):
        raise ValueError("out_dir is required: esm-lit generate out_dir=PATH [dataset=NAME ...]")
    d = cfg.dataset
    _need(len(d.worlds) + len(d.loop_closure_worlds) > 0, "dataset.worlds", list(d.worlds), "a non-empty list")
    for key in ("episodes_per_world", "loop_closure_episodes", "steps", "loop_closure_steps"):
        v = getattr(d, key)
        _need(v >= 1, f"dataset.{key}", v, "a positive integer")
    s = d.sensor
    _need(len(s.image_size) == 2 and min(s.image_size) >= 8, "dataset.sensor.image_size", list(s.image_size),
          "[H, W] with both >= 8 pixels")
    _need(math.isfinite(s.hfov_deg) and 10 <= s.hfov_deg <= 170, "dataset.sensor.hfov_deg", s.hfov_deg,
          "in [10, 170] degrees")
    _need(s.camera_height > 0, "dataset.sensor.camera_height", s.camera_height, "> 0 metres")
    la = d.laser
    if la.fov_deg is not None:
        _need(0 < la.fov_deg <= 360, "dataset.laser.fov_deg", la.fov_deg, "in (0, 360] degrees (or null)")
    _need(la.n_rays >= 2, "dataset.laser.n_rays", la.n_rays, "an integer >= 2")
    _need(la.max_range > 0, "dataset.laser.max_range", la.max_range, "> 0 metres")
    _need(la.height >= 0, "dataset.laser.height", la.height, ">= 0 metres")
    m = d.maps
    size, extent = map_geometry(m)
    _need(size >= 1, "dataset.maps.size", size, "a positive integer")
    _need(extent > 0, "dataset.maps.extent_m", extent, "> 0 metres")
    for key in ("supersample", "accum_window", "global_supersample"):
        _need(getattr(m, key) >= 1, f"dataset.maps.{key}", getattr(m, key), "a positive integer")
    _need(m.window_stride >= 0, "dataset.maps.window_stride", m.window_stride, ">= 0")
    _need(m.global_cell_m > 0, "dataset.maps.global_cell_m", m.global_cell_m, "> 0 metres")
    _need(m.global_margin_m >= 0, "dataset.maps.global_margin_m", m.global_margin_m, ">= 0 metres")
    _need(all(int(t) >= 1 for t in m.global_steps), "dataset.maps.global_steps", list(m.global_steps),
          "a list of steps >= 1")
    _need(m.global_every >= 0, "dataset.maps.global_every", m.global_every, ">= 0 steps")
    from esm_lit.sim.noise import NoiseSpec
    from esm_lit.sim.trajectory import TrajectorySpec, check_trajectory
    tr = d.trajectory
    for key, lim in (("max_turn_deg", math.degrees(geo.MAX_TURN_RAD)), ("max_step_m", geo.MAX_STEP_M)):
        v = getattr(tr, key)
        _need(0 < v <= lim + 1e-9, f"dataset.trajectory.{key}", v, f"in (0, {lim:g}] (the paper's egomotion limit)")
    try:
        check_trajectory(TrajectorySpec(**planner_kwargs(tr)),
                         key="dataset.trajectory")
        NoiseSpec(**{k: getattr(d.noise, k) for k in d.noise})
    except ValueError as e:
        msg = str(e)
        raise ValueError(msg if msg.startswith("dataset.") else f"dataset.{msg}") from None
    _need(cfg.workers >= 1, "workers", cfg.workers, "a positive integer")
    _need(cfg.batch_size >= 1, "batch_size", cfg.batch_size, "a positive integer")
    _need(cfg.layout in LAYOUTS, "layout", cfg.layout, f"one of {list(LAYOUTS)}")
    if tr.record is not None:
        _check_record(d)
    out = Path(str(cfg.out_dir))
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"out_dir {str(out)!r} is not writable ({e.strerror or e})") from None
