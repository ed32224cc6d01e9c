"""Typed schema of ``esm-lit generate`` (conf/generate.yaml + conf/dataset/*.yaml), stored in Hydra's ConfigStore.

``register_generate_schema()`` stores ``generate_schema`` (GenerateConfig); conf/generate.yaml lists it first in
its defaults, so a misspelt key (``dataset.stpes=10``) or a wrong type fails with the key's name. ``checks.py``
then validates values (sizes, fields of view, egomotion limits, output folder) before any work starts.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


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
class DoomConfig:
    render_size: List[int] = field(default_factory=lambda: [120, 160])  # engine screen [H, W] (a ViZDoom resolution);
    #                                                                      frames are resized to sensor.image_size
    start: Optional[List[float]] = None    # [x m, y m, heading deg] start of every level (world frame); null = the
    #                                        level's player start
    min_start_area_m2: float = 50.0        # a player start reaching less free space (m²) than this is replaced by
    #                                        the deathmatch start reaching the most (doom/world.py); 0 = never


@dataclass
class DatasetConfig:
    name: str = "quick"                    # preset name, recorded in the manifest
    worlds: List[str] = field(default_factory=list)               # world names (sim.presets.get_world) or
    #                                                               'sdf:<path>' (a Gazebo SDF world file)
    loop_closure_worlds: List[str] = field(default_factory=list)  # routes that end back at the start
    levels: List[str] = field(default_factory=list)               # Doom levels '<wad>[:<MAP>]' (doom/wad.py),
    #                                                               episodes_per_world each; splits: doom/splits.py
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
    doom: DoomConfig = field(default_factory=DoomConfig)  # Doom levels only


#: Output layouts of ``esm-lit generate``.
LAYOUTS = ("esm", "twod3ds")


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
