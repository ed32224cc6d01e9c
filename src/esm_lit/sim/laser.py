"""A simulated 2D laser scanner: exact ray / box-edge intersection, vectorised over many poses (numba).

The laser sits at the agent's position (world frame, geometry.py), scans in the horizontal plane at ``height``
metres and sees the boxes of a ``World`` that block the laser and are taller than ``height`` (so at the default
0.3 m low furniture counts and visual-only decal cubes are invisible). Ray ``j`` points at agent-frame angle
``angles[j]`` (radians, 0 = forward, + = left); its range is the distance to the first edge it hits, or
``max_range`` when it hits nothing.

By default the rays cover the camera's horizontal field of view (what a frame can show); ``full_circle=True``
gives a 360-degree laser. Rays are evenly spaced, which lets the kernel visit, for each edge, only the rays inside
the edge's angular interval (cost ~ edges in range + rays x depth complexity, not edges x rays).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from esm_lit.sim.world import World


@dataclass(frozen=True)
class LaserSpec:
    """Laser geometry. fov_deg: angular field (0 < fov <= 360, ignored when ``full_circle``); n_rays >= 2;
    max_range > 0 metres; height >= 0 metres above the floor; full_circle: 360 degrees, rays at -pi + j*2pi/R."""

    fov_deg: float = 90.0
    n_rays: int = 181
    max_range: float = 8.0
    height: float = 0.3
    full_circle: bool = False

    def __post_init__(self) -> None:
        check_laser(self)

    @property
    def angles(self) -> np.ndarray:
        """(R,) float64 agent-frame ray angles, increasing (right to left)."""
        if self.full_circle:
            return -math.pi + np.arange(self.n_rays) * (2.0 * math.pi / self.n_rays)
        half = math.radians(self.fov_deg) / 2.0
        return np.linspace(-half, half, self.n_rays)


def check_laser(spec: LaserSpec, key: str = "laser") -> None:
    """ValueError naming ``<key>.<field>`` for an invalid laser setting."""
    if not (spec.full_circle or 0.0 < spec.fov_deg <= 360.0):
        raise ValueError(f"{key}.fov_deg must be in (0, 360], got {spec.fov_deg}")
    if int(spec.n_rays) != spec.n_rays or spec.n_rays < 2:
        raise ValueError(f"{key}.n_rays must be an integer >= 2, got {spec.n_rays}")
    if not spec.max_range > 0:
        raise ValueError(f"{key}.max_range must be > 0 metres, got {spec.max_range}")
    if not spec.height >= 0:
        raise ValueError(f"{key}.height must be >= 0 metres, got {spec.height}")


def laser_edges(world: World, height: float = 0.3) -> np.ndarray:
    """Edges the laser can hit: (E, 4) float64 x0 y0 x1 y1, each oriented counter-clockwise around its box
    (the box is on the edge's left), so an edge faces a viewer on its right."""
    edges, idx = world.edges(laser_only=True, min_height=height)
    if edges.shape[0] == 0:
        return np.zeros((0, 4))
    centre = (world.segments[idx, :2] + world.segments[idx, 2:]) / 2.0
    d = edges[:, 2:] - edges[:, :2]
    to_c = centre - edges[:, :2]
    ccw = d[:, 0] * to_c[:, 1] - d[:, 1] * to_c[:, 0] > 0  # box centre on the left
    out = edges.copy()
    out[~ccw] = edges[~ccw][:, [2, 3, 0, 1]]
    return np.ascontiguousarray(out)


@numba.njit(cache=True, parallel=True, fastmath=False)
def _cast_kernel(edges, poses, a0, step, n_rays, max_range, out, hit):  # pragma: no cover - compiled
    K = poses.shape[0]
    E = edges.shape[0]
    two_pi = 2.0 * math.pi
    cosr = np.empty(n_rays)
    sinr = np.empty(n_rays)
    for j in range(n_rays):
        cosr[j] = math.cos(a0 + j * step)
        sinr[j] = math.sin(a0 + j * step)
    for k in numba.prange(K):
        ox, oy, th = poses[k, 0], poses[k, 1], poses[k, 2]
        c, s = math.cos(th), math.sin(th)
        for j in range(n_rays):
            out[k, j] = max_range
            hit[k, j] = -1
        for e in range(E):
            wx0 = edges[e, 0] - ox
            wy0 = edges[e, 1] - oy
            wx1 = edges[e, 2] - ox
            wy1 = edges[e, 3] - oy
            # broad phase: the edge's bounding box against the range disc
            if (wx0 > max_range and wx1 > max_range) or (wx0 < -max_range and wx1 < -max_range):
                continue
            if (wy0 > max_range and wy1 > max_range) or (wy0 < -max_range and wy1 < -max_range):
                continue
            # back-face culling: the viewer must be on the edge's right (outside the box)
            if (wx1 - wx0) * (-wy0) - (wy1 - wy0) * (-wx0) >= 0.0:
                continue
            # into the agent frame (f forward, l left)
            f0 = c * wx0 + s * wy0
            l0 = -s * wx0 + c * wy0
            f1 = c * wx1 + s * wy1
            l1 = -s * wx1 + c * wy1
            ang0 = math.atan2(l0, f0)
            ang1 = math.atan2(l1, f1)
            span = ang1 - ang0
            span = (span + math.pi) % two_pi - math.pi
            lo = ang0 if span >= 0 else ang1
            span = abs(span)
            rel = (lo - a0) % two_pi
            ef = f1 - f0
            el = l1 - l0
            for rep in range(2):  # the interval, and its copy one turn down (it may wrap past a0)
                start = rel - rep * two_pi
                j0 = int(math.ceil(start / step - 1e-9))
                j1 = int(math.floor((start + span) / step + 1e-9))
                if j0 < 0:
                    j0 = 0
                if j1 > n_rays - 1:
                    j1 = n_rays - 1
                for j in range(j0, j1 + 1):
                    dx, dy = cosr[j], sinr[j]
                    den = dx * el - dy * ef
                    if den == 0.0:
                        continue
                    t = (f0 * el - l0 * ef) / den
                    u = (f0 * dy - l0 * dx) / den
                    if t > 0.0 and -1e-12 <= u <= 1.0 + 1e-12 and t < out[k, j]:
                        out[k, j] = t
                        hit[k, j] = e


def cast_rays(edges: np.ndarray, poses: np.ndarray, spec: LaserSpec) -> tuple[np.ndarray, np.ndarray]:
    """Laser ranges for many poses at once.

    edges: (E, 4) from ``laser_edges`` (counter-clockwise box edges). poses: (K, 3) world (x, y, theta).
    Returns (ranges (K, R) float32 metres, ``spec.max_range`` where a ray hits nothing within range;
    hits (K, R) int32 index of the edge each ray hit, -1 for none). ``gt.scan_polygons`` uses the hit ids to
    join rays that land on the same edge with a straight chord.
    """
    poses = np.ascontiguousarray(np.asarray(poses, dtype=np.float64).reshape(-1, 3))
    angles = spec.angles
    step = float(angles[1] - angles[0])
    out = np.empty((poses.shape[0], spec.n_rays), dtype=np.float64)
    hit = np.empty((poses.shape[0], spec.n_rays), dtype=np.int32)
    _cast_kernel(np.ascontiguousarray(edges, dtype=np.float64).reshape(-1, 4), poses, float(angles[0]), step,
                 spec.n_rays, float(spec.max_range), out, hit)
    return out.astype(np.float32), hit


class Laser:
    """A laser bound to one world: ``Laser(world, spec).scan(poses (K,3)) -> (ranges (K,R) float32, hits (K,R))``."""

    def __init__(self, world: World, spec: LaserSpec | None = None) -> None:
        self.world = world
        self.spec = spec or LaserSpec()
        self.edges = laser_edges(world, self.spec.height)

    @property
    def angles(self) -> np.ndarray:
        return self.spec.angles

    def scan(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return cast_rays(self.edges, poses, self.spec)
