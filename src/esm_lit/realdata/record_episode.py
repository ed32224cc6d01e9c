"""Render a recorded trajectory (the authors' ``rec_*.txt`` / ``pose*.mat``) in a World -- e.g. one imported from
SDF (sim/sdf.py) -- and derive its laser ground truth: the simulator counterpart of the authors' Gazebo replay.

    from esm_lit.sim.sdf import load_sdf_world
    from esm_lit.realdata.record_episode import episode_from_record
    ep = episode_from_record(load_sdf_world("world2wd.world"), "rec_world2.txt", episode_id="world2", split="train")
    write_episode(ep, "data/sdf/train/world2")

Poses: record rows are body poses; the agent pose is (x, y, yaw + pi) (the camera looks along body -x, see
realdata/authors.py). The camera defaults follow the authors' URDF (1.58 m high, 2.4 rad = 137.5 deg horizontal
FOV), the laser their Hokuyo (0.88 m high), restricted to the camera's field of view.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from esm_lit import geometry
from esm_lit.episodes.format import Episode
from esm_lit.realdata.authors import AUTHORS_HFOV_DEG, record_poses
from esm_lit.realdata.depth_scan import maps_from_scans
from esm_lit.sim.laser import Laser, LaserSpec
from esm_lit.sim.render import Renderer

__all__ = ["episode_from_record", "record_poses"]


def episode_from_record(world, record_path: str | os.PathLike, *, episode_id: str, split: str,
                        frames: tuple[int, int] | None = None, width: int = 64, height: int = 64,
                        hfov_deg: float = AUTHORS_HFOV_DEG, camera_height: float = 1.58, laser_height: float = 0.88,
                        n_rays: int = 181, max_range: float = 30.0, map_size: int = 32, map_extent_m: float = 15.36,
                        accum_window: int = 32, window_stride: int = 10, supersample: int = 8) -> Episode:
    """An Episode of the record's poses rendered in ``world`` with exact laser GT (sim/laser.py + sim/gt.py).

    frames: (first, last) 1-based inclusive record rows to use (default all). Returns frames, depth, poses, deltas
    (measured = true), scan_ranges, local/accum maps, fixed windows every ``window_stride`` steps, place_label.
    """
    record_path = Path(record_path)
    pose = record_poses(record_path, frames)
    rnd = Renderer(world, width=width, height=height, hfov_deg=hfov_deg, camera_height=camera_height)
    out = rnd.render_full(pose)
    spec = LaserSpec(fov_deg=hfov_deg, n_rays=n_rays, max_range=max_range, height=laser_height)
    ranges, hits = Laser(world, spec).scan(pose)
    T = pose.shape[0]
    starts = np.arange(0, T - accum_window + 1, window_stride, dtype=np.int32) if T >= accum_window else None
    maps = maps_from_scans(pose, spec.angles, ranges, map_size, map_extent_m, accum_window, starts, supersample,
                           hits)
    delta = geometry.deltas_from_poses(pose)
    depth = np.where(np.isfinite(out.depth), out.depth, np.nan).astype(np.float16)
    arrays = {"frames": out.rgb, "depth": depth, "pose": pose, "delta": delta, "delta_measured": delta.copy(),
              "pose_measured": pose.copy(), "scan_ranges": ranges.astype(np.float32),
              "place_label": out.decal.astype(np.int16), **maps}
    if starts is not None:
        arrays["window_starts"] = starts
    meta = {"episode_id": episode_id, "split": split, "world": {"name": world.name, "kind": world.kind,
                                                               "fingerprint": world.fingerprint()},
            "sensor": {"image_size": [height, width], "hfov_deg": float(hfov_deg), "map_size": int(map_size),
                       "map_extent_m": float(map_extent_m), "accum_window": int(accum_window),
                       "camera_height": float(camera_height),
                       "laser": {"fov_deg": float(hfov_deg), "n_rays": int(n_rays), "max_range": float(max_range),
                                 "height": float(laser_height)}},
            "source": {"kind": "record", "record": str(record_path), "rows": int(T)}}
    return Episode(arrays, meta)
