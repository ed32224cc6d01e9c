"""Test oracle for Doom ground truth: free space seen in the engine's own depth buffer, back-projected along the
middle rows of each screen column into the top-down plane (metres), compared with the ground-truth maps.

The depth buffer holds uint8 steps of the perpendicular distance; its scale (map units per step, and an offset) is
fitted once on a training level (freedoom2 MAP01) by ``calibrate``, never on a test level.
"""
from __future__ import annotations

import math

import numpy as np

from esm_lit import geometry as geo
from esm_lit.doom.drive import drive
from esm_lit.doom.engine import HFOV_DEG

MID_ROWS = slice(-2, 2)          # rows around the horizon, relative to H/2


def column_angles(width: int) -> np.ndarray:
    """(W,) angle of each screen column's centre, radians, + = left of the view axis."""
    f = (width / 2) / math.tan(math.radians(HFOV_DEG) / 2)
    return np.arctan((width / 2 - (np.arange(width) + 0.5)) / f)


def middle_depth(depth: np.ndarray) -> np.ndarray:
    """(T, W) nearest depth step over the middle rows of (T, H, W) uint8 buffers."""
    h = depth.shape[1] // 2
    return depth[:, h + MID_ROWS.start:h + MID_ROWS.stop].min(axis=1).astype(np.float64)


def ray_hits(walls_m: np.ndarray, pose: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(W,) distance (m) from ``pose`` along heading + angles to the first wall segment (inf when none)."""
    d = np.stack([np.cos(pose[2] + angles), np.sin(pose[2] + angles)], axis=1)        # (W, 2)
    p0, e = walls_m[:, :2], walls_m[:, 2:] - walls_m[:, :2]                            # (S, 2)
    rel = p0 - pose[:2]
    den = d[:, None, 0] * (-e[None, :, 1]) + d[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (rel[None, :, 0] * (-e[None, :, 1]) + rel[None, :, 1] * e[None, :, 0]) / den
        u = (d[:, None, 0] * rel[None, :, 1] - d[:, None, 1] * rel[None, :, 0]) / den
    t = np.where((t > 0) & (u >= 0) & (u <= 1), t, np.inf)
    return t.min(axis=1)


def calibrate(session, walls_m: np.ndarray, start: np.ndarray, size=(64, 64)) -> tuple[float, float]:
    """(units per depth step a, offset b) with perpendicular distance ~= a * step + b, fitted on a full turn at
    ``start`` (36 steps of 10 degrees) against the walls' exact distances, on the steps where the two agree to
    within 15 % (sprites and lower/upper wall parts in front of a wall fall out)."""
    poses = np.array([[start[0], start[1], start[2] + math.radians(10.0 * i)] for i in range(36)])
    got, _, depth, _ = drive(session, poses, size, 0.1, 10.0)
    ang = column_angles(depth.shape[2])
    z = np.stack([ray_hits(walls_m, p, ang) * np.cos(ang) for p in got]) / geo.DOOM_UNIT_M   # units
    dv = middle_depth(depth)
    ok = np.isfinite(z) & (dv > 2) & (dv < 250)
    a0 = np.median(z[ok] / dv[ok])
    ok &= np.abs(z / np.maximum(dv, 1e-9) / a0 - 1) < 0.15
    a, b = np.polyfit(dv[ok], z[ok], 1)
    return float(a), float(b)


def depth_free_points(poses: np.ndarray, depth: np.ndarray, scale: tuple[float, float], max_range_m: float,
                      spacing_m: float = 0.05, near_m: float = 0.2) -> np.ndarray:
    """(P, 2) world points on the free part of every column's ray: from ``near_m`` to the lower bound of its depth
    step (one step under the fitted distance), capped at ``max_range_m``."""
    a, b = scale
    ang = column_angles(depth.shape[2])
    dv = middle_depth(depth)
    z_lo = np.maximum(a * (dv - 1) + b, 0.0) * geo.DOOM_UNIT_M                   # (T, W) metres, perpendicular
    r = np.minimum(z_lo / np.cos(ang)[None], max_range_m)
    pts = []
    steps = np.arange(near_m, max_range_m, spacing_m)
    for t in range(len(poses)):
        for c in np.nonzero(r[t] > near_m)[0]:
            s = steps[steps < r[t, c]]
            f, l = s * math.cos(ang[c]), s * math.sin(ang[c])
            pts.append(geo.agent_to_world(poses[t], np.stack([f, l], axis=1)))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def inside_fraction(points: np.ndarray, grid: np.ndarray, origin, cell: float) -> float:
    """Fraction of world points whose world-map cell has ``grid > 0``."""
    uv = np.floor(geo.world_to_grid(points, origin, cell)).astype(int)
    H, W = grid.shape
    ok = (uv[:, 0] >= 0) & (uv[:, 0] < H) & (uv[:, 1] >= 0) & (uv[:, 1] < W)
    inside = np.zeros(len(points), bool)
    inside[ok] = grid[uv[ok, 0], uv[ok, 1]] > 0
    return float(inside.mean()) if len(points) else float("nan")


def local_inside_fraction(depth: np.ndarray, scale: tuple[float, float], local_maps: np.ndarray, extent_m: float,
                          spacing_m: float = 0.05, near_m: float = 0.2) -> float:
    """Per-step check: the fraction of each step's depth-free points (agent frame, inside the local map's square)
    that fall in cells with ``local_maps[t] > 0`` (the current-step ground-truth map, (T, N, N))."""
    a, b = scale
    T, N = local_maps.shape[0], local_maps.shape[1]
    ang = column_angles(depth.shape[2])
    z_lo = np.maximum(a * (middle_depth(depth) - 1) + b, 0.0) * geo.DOOM_UNIT_M
    r = z_lo / np.cos(ang)[None]
    steps = np.arange(near_m, extent_m, spacing_m)
    n_in = n_all = 0
    for t in range(T):
        s = steps[None, :] * (steps[None, :] < r[t][:, None])                     # (W, S), 0 = not free
        f, l = s * np.cos(ang)[:, None], s * np.sin(ang)[:, None]
        pts = np.stack([f[s > 0], l[s > 0]], axis=1)
        uv = np.floor(geo.agent_to_map(pts, N, extent_m / N)).astype(int)
        ok = (uv >= 0).all(axis=1) & (uv < N).all(axis=1)
        n_all += int(ok.sum())
        n_in += int((local_maps[t][uv[ok, 0], uv[ok, 1]] > 0).sum())
    return n_in / max(n_all, 1)
