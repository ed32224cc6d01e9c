"""``esm-lit bench sim_render``: frames/s of the egocentric renderer alone (64x64 RGB-D, no laser, no GT).

Figures: ``maze1.b1_fps`` / ``maze1.b64_fps`` (single-threaded kernel, poses spread over the reachable space,
one pose batch per call), ``maze1.b64_parallel_fps`` (numba threads), ``indoor1.b64_fps``. Wall-clock time of
the render calls only; the JIT compile and the first call are excluded.
"""
from __future__ import annotations

import time

import numpy as np

from esm_lit.geometry import world_grid_cell_centres
from esm_lit.sim.occupancy import reachable_mask
from esm_lit.sim.presets import get_world
from esm_lit.sim.render import Renderer


def random_free_poses(world, n: int, seed: int = 0, clearance: float = 0.3) -> np.ndarray:
    """(n, 3) poses at random reachable cell centres (clearance m from boxes) with random headings."""
    fm = reachable_mask(world, 0.1, clearance)
    xy = world_grid_cell_centres(fm.mask.shape, fm.origin, fm.cell)[fm.mask]
    rng = np.random.default_rng(seed)
    return np.concatenate([xy[rng.integers(len(xy), size=n)], rng.uniform(-np.pi, np.pi, (n, 1))], axis=1)


def render_fps(world_name: str, batch: int, seconds: float = 2.0, parallel: bool = False, size: int = 64) -> float:
    """Frames per second of Renderer.render on ``world_name`` with ``batch`` poses per call."""
    world = get_world(world_name)
    r = Renderer(world, size, size, 90.0, parallel=parallel)
    poses = random_free_poses(world, 4096)
    r.render(poses[:batch])
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for i in range(0, len(poses) - batch + 1, batch):
            r.render(poses[i:i + batch])
            n += batch
    return n / (time.perf_counter() - t0)


def run(args) -> dict[str, float]:
    sec = 0.5 if getattr(args, "quick", False) else 3.0
    return {
        "maze1.b1_fps": render_fps("maze1", 1, sec),
        "maze1.b64_fps": render_fps("maze1", 64, sec),
        "maze1.b64_parallel_fps": render_fps("maze1", 64, sec, parallel=True),
        "indoor1.b64_fps": render_fps("indoor1", 64, sec),
    }
