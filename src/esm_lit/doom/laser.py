"""The ground-truth laser in a Doom level: the simulator's laser kernel (sim/laser.py) cast against the lines
that stop a horizontal ray at the scan height above the floor the player stands on (level.sight_lines), so the
scan looks over drops and lower floors and is stopped by higher ones, as the camera is. Poses are grouped by their
floor height (map units, from the engine); each group is one call of the kernel.
"""
from __future__ import annotations

import functools

import numpy as np

from esm_lit import geometry as geo
from esm_lit.doom.engine import Sector
from esm_lit.doom.level import WALL_HEIGHT_M, WALL_THICKNESS_M, line_table, sight_lines
from esm_lit.sim.laser import LaserSpec, cast_rays, laser_edges
from esm_lit.sim.world import World


class DoomLaser:
    """``DoomLaser(sectors, spec).scan(poses (K, 3) m/rad, floor_z (K,) map units) -> (ranges (K, R) float32 m,
    hits (K, R) int32)`` with ``spec.height`` metres above each pose's floor as the scan height."""

    def __init__(self, sectors: list[Sector], spec: LaserSpec) -> None:
        self.sectors, self.spec = sectors, spec
        self.table = line_table(sectors)

    @property
    def angles(self) -> np.ndarray:
        return self.spec.angles

    @functools.lru_cache(maxsize=64)
    def _edges(self, z_units: float) -> np.ndarray:
        lines = sight_lines(self.sectors, z_units, self.table)
        if len(lines) == 0:
            return np.zeros((0, 4))
        w = World(name="sight", segments=lines * geo.DOOM_UNIT_M, thickness=WALL_THICKNESS_M, height=WALL_HEIGHT_M,
                  texture=0, decal=-1, blocks_laser=True, kind="doom")
        return laser_edges(w, 0.0)

    def scan(self, poses: np.ndarray, floor_z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        poses = np.asarray(poses, np.float64).reshape(-1, 3)
        ranges = np.empty((len(poses), self.spec.n_rays), np.float32)
        hits = np.empty((len(poses), self.spec.n_rays), np.int32)
        z_scan = np.round(np.asarray(floor_z, np.float64) + self.spec.height / geo.DOOM_UNIT_M, 3)
        for z in np.unique(z_scan):
            k = np.nonzero(z_scan == z)[0]
            ranges[k], hits[k] = cast_rays(self._edges(float(z)), poses[k], self.spec)
        return ranges, hits
