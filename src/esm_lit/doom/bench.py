"""``sim.vizdoom_frames_per_s`` of ``esm-lit bench sim``: engine frames with their ground truth per second, the
same work as the simulator's ``frames_per_s`` -- a planned trajectory in freedoom2 MAP01 driven in the engine
(64x64 frames resized from 160x120), the Doom laser's scans, visibility polygons, current map and 32-step
accumulated map per frame. The timing loop is bench/sim.py's, the same as the simulator's figure."""
from __future__ import annotations

from typing import Callable

import numpy as np

from esm_lit.doom import world as doom_world
from esm_lit.doom.drive import drive
from esm_lit.doom.laser import DoomLaser
from esm_lit.sim import gt
from esm_lit.sim.laser import LaserSpec
from esm_lit.sim.trajectory import Planner, TrajectorySpec

LEVEL = "doom:freedoom2.wad:MAP01"
#: the laser of conf/dataset/vizdoom.yaml: the camera's field of view, at eye height
LASER = LaserSpec(fov_deg=90.0, height=1.28)


def frame_work(T: int) -> Callable[[], None]:
    """One call drives a ``T``-step trajectory in the engine and makes its ground truth (what one timed round of
    ``sim.vizdoom_frames_per_s`` does); the level is loaded and the trajectory planned once, here."""
    world = doom_world.load_world(LEVEL)
    poses, _ = Planner(world, TrajectorySpec(random_start=True)).plan(T, np.random.default_rng(0))
    session = doom_world.session(doom_world.level_ref(LEVEL), 160, 120)
    laser = DoomLaser(session.sectors(), LASER)

    def once() -> None:
        p, _, _, z = drive(session, poses, (64, 64), 0.1, 10.0)
        r, h = laser.scan(p, z)
        polys = gt.scan_polygons(p, laser.angles, r, h)
        steps = np.arange(T)
        gt.egocentric_maps(polys, p, gt.sliding_windows(T, 1), steps, 32, 7.68, 8)
        gt.egocentric_maps(polys, p, gt.sliding_windows(T, 32), steps, 32, 7.68, 8)

    return once
