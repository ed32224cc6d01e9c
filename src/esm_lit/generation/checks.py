"""Value checks of a composed GenerateConfig (the schema checks keys and types): ``check_config`` raises a
ValueError naming the key before any work starts, and creates and probes ``out_dir``."""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from esm_lit import geometry as geo
from esm_lit.doom.engine import HFOV_DEG as DOOM_HFOV_DEG
from esm_lit.generation.schema import LAYOUTS
from esm_lit.generation.settings import map_geometry, planner_kwargs, record_poses
from esm_lit.sim.noise import NoiseSpec
from esm_lit.sim.trajectory import TrajectorySpec, check_trajectory


def _check_record(d: Any) -> None:
    n = record_poses(d.trajectory.record).shape[0]
    for names, n_ep, steps in ((d.worlds, d.episodes_per_world, d.steps),
                               (d.loop_closure_worlds, d.loop_closure_episodes, d.loop_closure_steps)):
        if len(names) and n_ep * steps > n:
            raise ValueError(f"dataset.trajectory.record: {d.trajectory.record} has {n} poses, fewer than "
                             f"{n_ep} episodes x {steps} steps")


def check_doom(cfg: Any) -> None:
    """Settings that Doom levels (``dataset.levels``) need: the engine's 90-degree camera, its screen size, no
    depth store, record replay or 2D3DS layout (the engine renders; those need the simulator's camera)."""
    d = cfg.dataset
    _need(abs(d.sensor.hfov_deg - DOOM_HFOV_DEG) < 1e-9, "dataset.sensor.hfov_deg", d.sensor.hfov_deg,
          f"{DOOM_HFOV_DEG:g} with dataset.levels (the engine's horizontal field of view)")
    _need(len(d.doom.render_size) == 2, "dataset.doom.render_size", list(d.doom.render_size), "[H, W]")
    _need(not d.sensor.store_depth, "dataset.sensor.store_depth", d.sensor.store_depth, "false with dataset.levels")
    _need(d.trajectory.record is None, "dataset.trajectory.record", d.trajectory.record,
          "null with dataset.levels (routes are planned in the level)")
    _need(cfg.layout == "esm", "layout", cfg.layout, "'esm' with dataset.levels")
    _need(d.doom.min_start_area_m2 >= 0, "dataset.doom.min_start_area_m2", d.doom.min_start_area_m2, ">= 0 m²")
    if d.doom.start is not None:
        _need(len(d.doom.start) == 3, "dataset.doom.start", list(d.doom.start), "[x m, y m, heading deg] or null")


def _need(ok: bool, key: str, value: Any, what: str) -> None:
    if not ok:
        raise ValueError(f"{key} must be {what}, got {value!r}")


def check_config(cfg: Any) -> None:
    """Validate values of a composed GenerateConfig; ValueError naming the key. Creates and probes ``out_dir``."""
    if OmegaConf.is_config(cfg) and OmegaConf.is_missing(cfg, "out_dir"):
        raise ValueError("out_dir is required: esm-lit generate out_dir=PATH [dataset=NAME ...]")
    d = cfg.dataset
    _need(len(d.worlds) + len(d.loop_closure_worlds) + len(d.levels) > 0, "dataset.worlds", list(d.worlds),
          "a non-empty list (or dataset.levels)")
    if len(d.levels):
        check_doom(cfg)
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
    if m.window_stride > 0:  # fixed-start windows of accum_window steps: an episode must hold at least one
        for names, key in ((d.worlds, "steps"), (d.loop_closure_worlds, "loop_closure_steps")):
            steps = getattr(d, key)
            _need(not len(names) or steps >= m.accum_window, f"dataset.{key}", steps,
                  f">= dataset.maps.accum_window={m.accum_window} (each episode's fixed windows are that long; "
                  f"or dataset.maps.window_stride=0 for no windows)")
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
