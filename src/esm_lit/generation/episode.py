"""One episode of ``esm-lit generate``: a pre-planned trajectory (sim.trajectory; or rows of a record file,
``dataset.trajectory.record``) -> measured egomotion (sim.noise) -> camera frames and decal labels (sim.render, in
batches of ``batch_size`` poses; for a Doom level, the engine's frames along the driven route, doom/drive.py) -> laser
scans (sim.laser; doom/laser.py in a Doom level) -> current, accumulated, fixed-start-window and
world-frame free-space maps (sim.gt) and the layout occupancy (sim.occupancy).

This module runs in the workers (it loads numba through the renderer and the laser); the parent process imports
it only when it generates episodes itself (``workers=1``).
"""
from __future__ import annotations

import functools
import json
from typing import Any

import numpy as np

from esm_lit import geometry
from esm_lit.doom import world as doom_world
from esm_lit.doom.drive import drive as doom_drive
from esm_lit.doom.laser import DoomLaser
from esm_lit.episodes.format import Episode
from esm_lit.generation.jobs import EpisodeJob
from esm_lit.generation.settings import map_geometry, planner_kwargs, record_poses, settings_hash
from esm_lit.generation.worlds import cached_world, doom_args, file_stamp, get_world, world_stamp
from esm_lit.realdata.export_twod3ds import export_episode
from esm_lit.sim import gt
from esm_lit.sim.laser import Laser, LaserSpec
from esm_lit.sim.noise import NoiseSpec, measure_egomotion, measured_poses
from esm_lit.sim.occupancy import grid_frame, occupancy_grid
from esm_lit.sim.render import Renderer
from esm_lit.sim.trajectory import Planner, TrajectorySpec

#: ``meta.source.generator`` of the episodes: the writer's module name when the format was fixed, kept as it is so
#: that the same seed gives byte-identical episodes (the code now lives in esm_lit.generation).
GENERATOR = "esm_lit.episodes.generate"


def laser_spec(d: Any) -> LaserSpec:
    """The LaserSpec of ``dataset.laser`` (``fov_deg`` null = the camera's ``sensor.hfov_deg``)."""
    la = d["laser"]
    fov = la["fov_deg"] if la["fov_deg"] is not None else d["sensor"]["hfov_deg"]
    return LaserSpec(fov_deg=float(fov), n_rays=int(la["n_rays"]), max_range=float(la["max_range"]),
                     height=float(la["height"]), full_circle=bool(la["full_circle"]))


class WorldTools:
    """Per-world renderer, laser and planner, built once per process and world."""

    def __init__(self, name: str, d: Any, loop_closure: bool, stamp: tuple[int, int] | None = None) -> None:
        s, tr = d["sensor"], d["trajectory"]
        self.doom = None                     # a Doom level: the engine renders (doom/drive.py), no Renderer
        if doom_world.is_doom(name):
            self.world = get_world(name, d)
            self.doom = doom_world.session(doom_world.level_ref(name), *doom_args(d)[2])
            self.doom_laser = DoomLaser(self.doom.sectors(), laser_spec(d))
            self.renderer = None
        else:
            self.world = cached_world(name, stamp)
            self.renderer = Renderer(self.world, width=s["image_size"][1], height=s["image_size"][0],
                                     hfov_deg=s["hfov_deg"], camera_height=s["camera_height"])
        self.laser = Laser(self.world, laser_spec(d))
        rec = tr.get("record")
        self.record = None if rec is None else _record(str(rec), file_stamp(str(rec)))
        self.planner = None
        if self.record is None:
            rs = bool(tr.get("random_start")) and not loop_closure
            self.planner = Planner(self.world, TrajectorySpec(return_home=loop_closure, random_start=rs,
                                                              **planner_kwargs(tr)))

    def trajectory(self, job: EpisodeJob, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(poses (T, 3), delta (T, 3)): planned, or record rows [index*steps, (index+1)*steps)."""
        if self.record is None:
            return self.planner.plan(job.steps, rng)
        poses = self.record[job.index * job.steps:(job.index + 1) * job.steps].copy()
        return poses, geometry.deltas_from_poses(poses)


@functools.lru_cache(maxsize=2)
def _record(path: str, stamp: tuple[int, int] | None) -> np.ndarray:
    return record_poses(path)


@functools.lru_cache(maxsize=4)
def _tools(name: str, d_json: str, loop_closure: bool, stamps: tuple) -> WorldTools:
    return WorldTools(name, json.loads(d_json), loop_closure, stamps[0])


def make_episode(job: EpisodeJob, d: dict, batch_size: int = 256, twod3ds_out: str | None = None) -> Episode:
    """Generate one episode (arrays + meta) from the plain-dict dataset settings ``d``; with ``twod3ds_out`` (the
    dataset root) also write it in the 2D3DS layout there (realdata/export_twod3ds.py) and name it in the meta."""
    rec = d["trajectory"].get("record")
    stamps = (world_stamp(job.world), None if rec is None else file_stamp(str(rec)))
    tools = _tools(job.world, json.dumps(d, sort_keys=True), job.loop_closure, stamps)
    world = tools.world
    rng = np.random.default_rng(job.seed)
    poses, delta = tools.trajectory(job, rng)
    T = poses.shape[0]
    H, W = d["sensor"]["image_size"]
    if tools.doom is not None:               # driven in the engine: its poses and frames are the episode's
        tr = d["trajectory"]
        poses, frames, _, floor_z = doom_drive(tools.doom, poses, (H, W), tr["max_step_m"], tr["max_turn_deg"])
        delta = geometry.deltas_from_poses(poses)
        label = np.full(T, -1, np.int16)
    noise = NoiseSpec(**d["noise"])
    delta_m = measure_egomotion(delta, rng, noise)
    pose_m = measured_poses(delta_m, poses[0])
    if tools.doom is None:
        frames = np.empty((T, H, W, 3), np.uint8)
        depth = np.empty((T, H, W), np.float32)
        label = np.empty(T, np.int16)
        for a in range(0, T, batch_size):
            f = tools.renderer.render_full(poses[a:a + batch_size])
            frames[a:a + batch_size], depth[a:a + batch_size] = f.rgb, f.depth
            label[a:a + batch_size] = f.decal
    ranges, hits = tools.laser.scan(poses) if tools.doom is None else tools.doom_laser.scan(poses, floor_z)
    polys = gt.scan_polygons(poses, tools.laser.angles, ranges, hits)
    m = d["maps"]
    size, extent = map_geometry(m)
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
        "source": {"generator": GENERATOR, "settings_hash": settings_hash(d)},
    }
    if tools.doom is not None:
        ref = tools.doom.ref
        meta["source"]["doom"] = {"wad": str(ref.wad), "level": ref.level, "iwad": ref.iwad,
                                  "unit_m": geometry.DOOM_UNIT_M, "render_size": list(d["doom"]["render_size"])}
    if tools.record is not None:
        meta["source"]["record"] = {"path": str(d["trajectory"]["record"]),
                                    "rows": [job.index * job.steps + 1, job.index * job.steps + T]}
    if twod3ds_out is not None:
        seq = export_episode(twod3ds_out, job.world_folder, job.episode_id, job.index, job.split,
                             frames, depth, poses, tools.renderer.intrinsics,
                             d["sensor"]["hfov_deg"], d["sensor"]["camera_height"])
        meta["source"]["twod3ds_sequence"] = seq.relative_to(twod3ds_out).as_posix()
    return Episode(arrays, meta)
