"""Hand-made test worlds (square room, corridor, ring corridor, cluttered room) for the sim tests."""
from __future__ import annotations

import numpy as np

from esm_lit.sim.world import World


def square_room(side: float = 4.0, thickness: float = 0.2, height: float = 2.5) -> World:
    """Walls centred on the square [-side/2, side/2]^2; the free interior is (side - thickness)^2."""
    h = side / 2
    segs = [[-h, -h, h, -h], [h, -h, h, h], [h, h, -h, h], [-h, h, -h, -h]]
    return World("square_room", segs, thickness, height, 0, -1, True, start_pose=(0.0, 0.0, 0.0))


def ring_corridor(outer: float = 10.0, inner: float = 6.0, thickness: float = 0.2) -> World:
    """A square ring corridor of width (outer - inner) / 2 around a solid block; start in the south corridor."""
    o, i = outer / 2, inner / 2
    segs = [[-o, -o, o, -o], [o, -o, o, o], [o, o, -o, o], [-o, o, -o, -o],
            [-i, -i, i, -i], [i, -i, i, i], [i, i, -i, i], [-i, i, -i, -i]]
    return World("ring_corridor", segs, thickness, 2.5, 0, -1, True, start_pose=(0.0, -(o + i) / 2, 0.0))


def cluttered_room(seed: int = 0) -> World:
    """An 8 m room with a partition, random boxes (some low, one visual-only decal cube)."""
    rng = np.random.default_rng(seed)
    h = 4.0
    segs = [[-h, -h, h, -h], [h, -h, h, h], [h, h, -h, h], [-h, h, -h, -h], [0.0, -h, 0.0, 1.0]]
    thick = [0.2] * 5
    height = [2.5] * 5
    blocks = [True] * 5
    decal = [-1] * 5
    for _ in range(8):
        c = rng.uniform(-3.2, 3.2, 2)
        a = rng.uniform(0, np.pi)
        L = rng.uniform(0.2, 1.0)
        d = np.array([np.cos(a), np.sin(a)]) * L / 2
        segs.append([*(c - d), *(c + d)])
        thick.append(rng.uniform(0.1, 0.6))
        height.append(rng.choice([0.5, 1.0, 2.0]))
        blocks.append(True)
        decal.append(-1)
    segs.append([2.0, 2.0, 2.0, 2.0])       # an 0.8 m decal cube the laser cannot see
    thick.append(0.8)
    height.append(0.8)
    blocks.append(False)
    decal.append(3)
    return World("cluttered_room", segs, thick, height, 0, decal, blocks)


def point_in_boxes(world: World, pts: np.ndarray, shrink: float = 0.0, laser_only: bool = True,
                   min_height: float = 0.0) -> np.ndarray:
    """(P,) bool: points (P, 2) strictly inside some box footprint shrunk by ``shrink`` metres on every side."""
    keep = world.height > min_height
    if laser_only:
        keep &= world.blocks_laser
    seg = world.segments[keep]
    p0, p1 = seg[:, :2], seg[:, 2:]
    d = p1 - p0
    L = np.linalg.norm(d, axis=1)
    u = np.where(L[:, None] > 0, d / np.maximum(L, 1e-12)[:, None], [1.0, 0.0])
    half_len = np.where(L > 0, L / 2, world.thickness[keep] / 2)
    half_th = world.thickness[keep] / 2
    c = (p0 + p1) / 2
    rel = pts[:, None, :] - c[None]
    along = np.abs((rel * u[None]).sum(-1))
    across = np.abs(rel[..., 0] * -u[None, :, 1] + rel[..., 1] * u[None, :, 0])
    return ((along < half_len - shrink) & (across < half_th - shrink)).any(axis=1)


def segments_cross(a: np.ndarray, b: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(P,) bool: segment a[p] -> b[p] (P, 2) properly crosses any edge (E, 4)."""
    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    A, B = a[:, None, :], b[:, None, :]
    C, D = edges[None, :, :2], edges[None, :, 2:]
    d1, d2 = orient(A, B, C), orient(A, B, D)
    d3, d4 = orient(C, D, A), orient(C, D, B)
    return (((d1 > 0) != (d2 > 0)) & ((d3 > 0) != (d4 > 0))).any(axis=1)
