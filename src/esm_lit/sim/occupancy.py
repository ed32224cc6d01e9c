"""Top-down occupancy and free space of a World on a world-map grid (geometry.world_to_grid conventions).

The grid covers ``world.bounds(margin)``: ``origin = (x0, y0)`` is its top-left corner (xmin, ymax), rows go
south, columns east, cells of side ``cell`` metres.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import cv2
import numpy as np
from scipy import ndimage

from esm_lit.geometry import world_to_grid
from esm_lit.sim.world import World


class OccupancyGrid(NamedTuple):
    """grid: (H, W) uint8, fraction of each cell covered by boxes x 255; origin: (x0, y0) top-left corner (m);
    cell: side (m)."""

    grid: np.ndarray
    origin: tuple[float, float]
    cell: float


class FreeMask(NamedTuple):
    """mask: (H, W) bool, True where the cell centre is at least ``clearance`` from every box; origin, cell as in
    OccupancyGrid (the same grid as ``occupancy_grid`` with the same cell and margin)."""

    mask: np.ndarray
    origin: tuple[float, float]
    cell: float


def _select(world: World, laser_only: bool, min_height: float) -> np.ndarray:
    keep = world.height > min_height
    if laser_only:
        keep &= world.blocks_laser
    return world.box_corners()[keep]


def grid_frame(world: World, cell: float, margin: float) -> tuple[tuple[int, int], tuple[float, float]]:
    """Shape (H, W) and origin (x0, y0) of the grid covering ``world.bounds(margin)`` with cells of ``cell`` m."""
    if not cell > 0:
        raise ValueError(f"occupancy grid: cell must be positive, got {cell!r}")
    if margin < 0:
        raise ValueError(f"occupancy grid: margin must be >= 0, got {margin!r}")
    xmin, ymin, xmax, ymax = world.bounds(margin)
    h = max(1, int(math.ceil((ymax - ymin) / cell - 1e-9)))
    w = max(1, int(math.ceil((xmax - xmin) / cell - 1e-9)))
    return (h, w), (xmin, ymax)


def _raster(corners: np.ndarray, shape: tuple[int, int], origin, cell: float, supersample: int) -> np.ndarray:
    """Binary (H*s, W*s) uint8 coverage of the footprints on the s-times finer grid (subcell centre inside)."""
    s = supersample
    canvas = np.zeros((shape[0] * s, shape[1] * s), np.uint8)
    if len(corners):
        uv = world_to_grid(corners, origin, cell / s)            # (K, 4, 2) (row, col) in subcell units
        shift = 8
        # OpenCV puts integer coordinates at pixel centres: continuous (row, col) -> pixel coords (col-.5, row-.5)
        pts = np.rint((uv[..., ::-1] - 0.5) * (1 << shift)).astype(np.int32)
        cv2.fillPoly(canvas, list(pts), 1, lineType=cv2.LINE_8, shift=shift)
    return canvas


def occupancy_grid(world: World, cell: float, margin: float = 1.0, laser_only: bool = False,
                   min_height: float = 0.0, supersample: int = 4) -> OccupancyGrid:
    """Fraction of each cell covered by box footprints, x255 (uint8 (H, W)), by supersampled rasterisation
    (cv2.fillPoly on a grid ``supersample`` times finer, then block mean).

    laser_only: only boxes with ``blocks_laser``; min_height: only boxes taller than this (m).
    """
    if int(supersample) != supersample or supersample < 1:
        raise ValueError(f"occupancy grid: supersample must be a positive integer, got {supersample!r}")
    shape, origin = grid_frame(world, cell, margin)
    fine = _raster(_select(world, laser_only, min_height), shape, origin, cell, int(supersample))
    frac = fine.reshape(shape[0], supersample, shape[1], supersample).mean(axis=(1, 3))
    return OccupancyGrid(np.rint(frac * 255.0).astype(np.uint8), origin, float(cell))


def free_mask(world: World, cell: float, clearance: float, margin: float = 1.0, laser_only: bool = False,
              min_height: float = 0.0, supersample: int = 4) -> FreeMask:
    """Cells whose centre is at least ``clearance`` metres from every box footprint (bool (H, W)).

    Exact Euclidean distance transform of the ``supersample``-times finer raster, read at the subcells nearest
    each cell centre: ``d(centre) >= edt(q) - |q - centre| - half a subcell diagonal`` (the raster's error), so the
    test is conservative: a cell within ~one subcell of the limit may be called blocked, never the reverse
    (for boxes at least a subcell thick). The space outside the outer walls is free too: use ``reachable_mask``
    for the part an agent at ``start_pose`` can reach.
    """
    if clearance < 0:
        raise ValueError(f"free_mask: clearance must be >= 0, got {clearance!r}")
    if int(supersample) != supersample or supersample < 1:
        raise ValueError(f"free_mask: supersample must be a positive integer, got {supersample!r}")
    shape, origin = grid_frame(world, cell, margin)
    s = int(supersample)
    fine = _raster(_select(world, laser_only, min_height), shape, origin, cell, s)
    sub = cell / s
    edt = ndimage.distance_transform_edt(fine == 0).reshape(shape[0], s, shape[1], s) * sub
    mid = [s // 2] if s % 2 else [s // 2 - 1, s // 2]
    near = edt[:, mid][:, :, :, mid].min(axis=(1, 3))            # (H, W) over the central subcells
    off = 0.0 if s % 2 else sub * math.sqrt(0.5)
    centre_lb = np.where(near > 0, near - off - sub * math.sqrt(0.5), -1.0)
    return FreeMask(centre_lb >= clearance, origin, float(cell))


def reachable_mask(world: World, cell: float, clearance: float, margin: float = 1.0, laser_only: bool = False,
                   min_height: float = 0.0) -> FreeMask:
    """The 4-connected component of ``free_mask`` containing the cell of ``world.start_pose``.

    ValueError if the start pose itself is not free at this clearance.
    """
    fm = free_mask(world, cell, clearance, margin, laser_only, min_height)
    lab, _ = ndimage.label(fm.mask)
    r, c = np.floor(world_to_grid(np.asarray(world.start_pose[:2]), fm.origin, cell)).astype(int)
    if not (0 <= r < lab.shape[0] and 0 <= c < lab.shape[1]) or lab[r, c] == 0:
        raise ValueError(f"world {world.name!r}: start_pose {world.start_pose} is not in free space at "
                         f"clearance {clearance} m")
    return FreeMask(lab == lab[r, c], fm.origin, fm.cell)
