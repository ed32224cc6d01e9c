"""Egocentric RGB-D camera for a World: a vectorised 2.5D column raycaster (numba kernel in raycast_kernel.py).

Camera model: a pinhole at ``camera_height`` metres above the floor at the agent's pose, looking horizontally
along the heading, ``width x height`` pixels, horizontal field of view ``hfov_deg``, square pixels:
``focal = (width / 2) / tan(hfov / 2)`` pixels, principal point at the image centre. Column ``c`` looks along the
agent-frame direction ``(f, l) = (1, -x_c tan(hfov/2))`` with ``x_c = (c + 0.5) / width * 2 - 1`` (image-left =
agent's left). A point at height ``z_h`` and depth ``d`` (metres along the optical axis) projects to the row
coordinate ``height / 2 - focal (z_h - camera_height) / d`` (pixel r covers [r, r+1)).

Outputs per frame: RGB uint8 (H, W, 3); depth float32 (H, W), metres along the optical axis to the box face seen
in the pixel, ``+inf`` where only floor, ceiling or sky is seen; the decal (place label) covering most pixels.
Shading: texture x (ambient + sun_strength * max(0, face normal . sun_dir)), box tops in the mean texture colour,
a textured floor (and ceiling when ``world.ceiling_height > 0``, else a sky gradient), exponential fog by depth.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from esm_lit.sim import raycast_kernel
from esm_lit.sim.textures import TEXTURE_SIZE, decal_texture, make_texture, mip_stack
from esm_lit.sim.world import World

HFOV_RANGE_DEG = (10.0, 170.0)


class Frames(NamedTuple):
    """rgb (B, H, W, 3) uint8; depth (B, H, W) float32 metres (+inf: floor/ceiling/sky); decal (B,) int32 id of
    the decal covering the most pixels (-1: none); decal_pixels (B,) int32 how many pixels it covers."""

    rgb: np.ndarray
    depth: np.ndarray
    decal: np.ndarray
    decal_pixels: np.ndarray


def pack_rgb(img: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 -> (...) uint32 ``r | g << 8 | b << 16`` (one load per texel in the kernel)."""
    img = img.astype(np.uint32)
    return np.ascontiguousarray(img[..., 0] | (img[..., 1] << 8) | (img[..., 2] << 16))


def _check(name: str, ok: bool, value, what: str) -> None:
    if not ok:
        raise ValueError(f"Renderer: {name} must be {what}, got {value!r}")


def _edge_grid(edges: np.ndarray, cell: float, bounds) -> tuple[float, float, int, int, np.ndarray, np.ndarray]:
    """Bin edges (E, 4) x0 y0 x1 y1 into the cells of a uniform grid their bounding boxes overlap (CSR)."""
    x0, y0 = bounds[0], bounds[1]
    nx = max(1, int(math.ceil((bounds[2] - x0) / cell)))
    ny = max(1, int(math.ceil((bounds[3] - y0) / cell)))
    lo = np.minimum(edges[:, :2], edges[:, 2:]) - 1e-6
    hi = np.maximum(edges[:, :2], edges[:, 2:]) + 1e-6
    ilo = np.clip(np.floor((lo - (x0, y0)) / cell).astype(np.int64), 0, (nx - 1, ny - 1))
    ihi = np.clip(np.floor((hi - (x0, y0)) / cell).astype(np.int64), 0, (nx - 1, ny - 1))
    cells, ids = [], []
    for k in range(edges.shape[0]):
        gx, gy = np.meshgrid(np.arange(ilo[k, 0], ihi[k, 0] + 1), np.arange(ilo[k, 1], ihi[k, 1] + 1))
        c = (gy * nx + gx).ravel()
        cells.append(c)
        ids.append(np.full(c.shape, k))
    cells_a, ids_a = np.concatenate(cells), np.concatenate(ids)
    order = np.argsort(cells_a, kind="stable")
    start = np.zeros(nx * ny + 1, np.int64)
    np.add.at(start, cells_a + 1, 1)
    return x0, y0, nx, ny, np.cumsum(start), ids_a[order].astype(np.int64)


class Renderer:
    """Render egocentric RGB-D frames of one World for batches of poses.

    world: the World; width, height: image size in pixels (>= 8); hfov_deg: horizontal field of view in
    [10, 170] degrees; camera_height: metres above the floor (> 0); grid_cell: side (m) of the acceleration grid;
    parallel: split batches over numba's threads (``NUMBA_NUM_THREADS``; compiled on first use; the default
    single-threaded kernel is the better choice when several processes share the cores). All per-world arrays (edges, grid, texture mip stacks) are built once here.
    """

    def __init__(self, world: World, width: int = 64, height: int = 64, hfov_deg: float = 90.0,
                 camera_height: float = 1.2, grid_cell: float = 1.0, parallel: bool = False):
        _check("width", int(width) == width and width >= 8, width, "an integer >= 8")
        _check("height", int(height) == height and height >= 8, height, "an integer >= 8")
        lo, hi = HFOV_RANGE_DEG
        _check("hfov_deg", math.isfinite(hfov_deg) and lo <= hfov_deg <= hi, hfov_deg, f"in [{lo}, {hi}] degrees")
        _check("camera_height", math.isfinite(camera_height) and camera_height > 0, camera_height, "> 0 metres")
        _check("grid_cell", grid_cell > 0, grid_cell, "> 0 metres")
        self.world = world
        self.parallel = bool(parallel)
        self.width, self.height = int(width), int(height)
        self.hfov_deg, self.camera_height = float(hfov_deg), float(camera_height)
        tan_half = math.tan(math.radians(hfov_deg) / 2.0)
        self.focal = (self.width / 2.0) / tan_half
        x_ndc = (np.arange(self.width) + 0.5) / self.width * 2.0 - 1.0
        self._col_l = -x_ndc * tan_half
        self._build_geometry(grid_cell)
        self._build_appearance()

    # ------------------------------------------------------------------------------------------------------------
    def _build_geometry(self, grid_cell: float) -> None:
        w = self.world
        seg, box = w.edges()
        d = seg[:, 2:] - seg[:, :2]
        length = np.linalg.norm(d, axis=1)
        keep = length > 1e-9
        seg, box, d, length = seg[keep], box[keep], d[keep], length[keep]
        self._edges = np.ascontiguousarray(np.concatenate([seg[:, :2], d], axis=1))
        self._enorm = np.ascontiguousarray(np.stack([d[:, 1], -d[:, 0]], axis=1) / length[:, None])  # outward (CCW)
        self._elen = length
        self._ebox = box
        self._eheight = w.height[box].astype(np.float64)
        self._hmax = float(w.height.max())
        gx0, gy0, gnx, gny, self._cell_start, self._cell_edges = _edge_grid(seg, grid_cell, w.bounds(0.01))
        self._grid = np.array([gx0, gy0, grid_cell, gnx, gny], dtype=np.float64)

    def _build_appearance(self) -> None:
        w, lt = self.world, self.world.lighting
        levels = int(math.log2(TEXTURE_SIZE)) + 1
        stacks = [mip_stack(make_texture(name), levels) for name in w.textures]
        self.decal_ids = np.unique(w.decal[w.decal >= 0]).astype(np.int32)
        stacks += [mip_stack(decal_texture(int(i)), levels) for i in self.decal_ids]
        self._tex = pack_rgb(np.stack(stacks))
        box = self._ebox
        slot = w.texture[box].astype(np.int32)
        dslot = np.full(box.shape, -1, np.int32)
        has = w.decal[box] >= 0
        dslot[has] = np.searchsorted(self.decal_ids, w.decal[box][has]).astype(np.int32)
        slot[has] = len(w.textures) + dslot[has]
        self._etex, self._edecal = slot, dslot
        sun = np.asarray(lt.sun_dir, dtype=np.float64)
        sun = sun / max(float(np.linalg.norm(sun)), 1e-12)
        self._eshade = (lt.ambient + lt.sun_strength * np.maximum(0.0, self._enorm @ sun)).astype(np.float64)
        mean_rgb = np.stack(stacks)[:, 0].reshape(len(stacks), -1, 3).mean(axis=1)
        self._etop = np.ascontiguousarray(mean_rgb[slot] * (lt.ambient + 0.8 * lt.sun_strength))
        flat = np.empty((TEXTURE_SIZE, TEXTURE_SIZE, 3), np.uint8)
        flat[:] = np.clip(np.asarray(lt.floor_rgb) * 255.0, 0, 255).astype(np.uint8)
        floor = make_texture(w.floor_texture) if w.floor_texture else flat
        self._floor = pack_rgb(mip_stack(floor, levels))
        self._ceil = pack_rgb(mip_stack(make_texture(w.ceiling_texture), levels))
        # per background row: plane (0 floor, 1 ceiling, 2 sky), its depth, mip level, fog factor, light/colour
        yc = np.arange(self.height) + 0.5
        cy, cam, ceil_h = self.height / 2.0, self.camera_height, float(w.ceiling_height)
        kind = np.where(yc > cy, 0, np.where((ceil_h > cam) & (yc < cy), 1, 2)).astype(np.int64)
        hd = np.where(kind == 0, cam, np.where(kind == 1, ceil_h - cam, 1.0))
        with np.errstate(divide="ignore"):
            z = np.where(kind < 2, self.focal * hd / np.maximum(np.abs(yc - cy), 1e-9), 0.0)
        foot = z * TEXTURE_SIZE / self.focal * np.maximum(1.0, z / hd)    # texels per pixel (grazing footprint)
        self._bg_kind, self._bg_z = kind, z
        self._bg_lv = np.clip(np.floor(np.log2(np.maximum(foot, 1.0))), 0, levels - 1).astype(np.int64)
        fog = np.exp(-lt.fog_density * z)[:, None]
        light = np.where(kind == 0, lt.ambient + 0.5 * lt.sun_strength, lt.ambient + 0.15 * lt.sun_strength)
        rows = np.clip(yc / cy, 0.0, 1.0)                                   # 0 top .. 1 horizon
        sky = np.asarray(lt.ceiling_rgb) * 255.0 * (0.8 + 0.2 * rows)[:, None]
        self._bg_rgb = np.ascontiguousarray(np.where(kind[:, None] == 2, sky, light[:, None] * fog))
        self._bg_add = np.ascontiguousarray(np.asarray(lt.fog_rgb)[None, :] * 255.0 * (1.0 - fog))
        self._fog_rgb = np.asarray(lt.fog_rgb, dtype=np.float64) * 255.0
        self._fog = float(lt.fog_density)

    # ------------------------------------------------------------------------------------------------------------
    def render_full(self, poses: np.ndarray) -> Frames:
        """Render poses (B, 3) (x, y, theta; a single (3,) pose counts as B = 1): rgb, depth and decal labels."""
        p = np.asarray(poses, dtype=np.float64)
        if p.ndim == 1:
            p = p[None]
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"Renderer.render: poses must have shape (B, 3), got {np.shape(poses)}")
        if not np.isfinite(p).all():
            raise ValueError("Renderer.render: poses contain non-finite values")
        p = np.ascontiguousarray(p)
        b = p.shape[0]
        rgb = np.empty((b, self.height, self.width, 3), np.uint8)
        depth = np.empty((b, self.height, self.width), np.float32)
        nd = max(1, len(self.decal_ids))
        counts = np.zeros((b, self.width, nd), np.int32)
        if b:
            args = (p, self._col_l, self.focal, self.camera_height, self._edges, self._enorm, self._elen,
                    self._eheight, self._etex, self._edecal, self._eshade, self._etop, self._grid, self._cell_start,
                    self._cell_edges, self._hmax, self._tex, self._floor, self._ceil, self._bg_kind, self._bg_z,
                    self._bg_lv, self._bg_add, self._bg_rgb, self._fog, self._fog_rgb, rgb, depth, counts)
            if self.parallel and b > 1:
                raycast_kernel.render_frames_parallel(4 * numba.get_num_threads(), *args)
            else:
                raycast_kernel.render_frames(0, b, *args)
        per = counts.sum(axis=1)                                   # (B, ND)
        best = per.argmax(axis=1)
        npx = per[np.arange(b), best].astype(np.int32)
        ids = self.decal_ids[best] if len(self.decal_ids) else np.zeros(b, np.int32)
        decal = np.where(npx > 0, ids, -1).astype(np.int32)
        return Frames(rgb, depth, decal, npx)

    def render(self, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """poses (B, 3) -> (rgb uint8 (B, H, W, 3), depth float32 (B, H, W), metres along the optical axis)."""
        f = self.render_full(poses)
        return f.rgb, f.depth

    def visible_decal(self, poses: np.ndarray, min_pixels: int = 1) -> np.ndarray:
        """(B,) int32: per frame the id of the decal covering the most pixels, -1 if none covers ``min_pixels``."""
        f = self.render_full(poses)
        return np.where(f.decal_pixels >= min_pixels, f.decal, -1).astype(np.int32)

    @property
    def intrinsics(self) -> tuple[float, float, float]:
        """(focal px, cx px, cy px) of the pinhole (continuous pixel coordinates, pixel c covers [c, c+1))."""
        return self.focal, self.width / 2.0, self.height / 2.0
