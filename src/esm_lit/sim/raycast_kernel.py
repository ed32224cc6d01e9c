"""The numba kernel behind sim/render.py: a 2.5D column raycaster over a uniform grid of footprint edges.

For every (frame, column) ray it walks the grid cells along the ray (Amanatides-Woo), intersects the edges
binned in each cell, and paints box faces near to far: a box standing on the floor at depth z spans the rows from
its top ``cy - f (h - cam) / z`` down to its floor point ``cy + f cam / z``, and any farther box can only show above
the highest top painted so far (``lim``), because its floor point is higher on screen. A ray leaving a box (its
back face) paints the box's top colour, which is exactly the visible top face of a box lower than the camera.
Rows no box covered get floor/ceiling (or sky). The walk stops once the tallest box of the world could no longer
show above ``lim``. Depth is metres along the optical axis (the ray parameter, since the ray's forward component is
1); floor/ceiling/sky pixels get +inf.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

MAX_HITS_PER_CELL = 64


#: a multiple of every texture size, added before truncating texel coordinates so int() floors (and & wraps)
BIG = float(1 << 30)


@nb.njit(cache=True, fastmath=True, nogil=True, inline="always")
def _u8(c):
    """A colour value in [0, 255+] -> uint8, rounded."""
    return np.uint8(min(255.0, c + 0.5))


@nb.njit(cache=True, fastmath=True, nogil=True, inline="always")
def _dda_axis(p, d, g0, cell, i):
    """Grid walk along one axis: (ray parameter of the next cell boundary, parameter step per cell)."""
    if d > 1e-12:
        return (g0 + (i + 1) * cell - p) / d, cell / d
    if d < -1e-12:
        return (g0 + i * cell - p) / d, -cell / d
    return 1e30, 1e30


@nb.njit(cache=True, fastmath=True, nogil=True)
def render_frames(b0, b1, poses, col_l, focal, cam_h, edges, enorm, elen, eheight, etex, edecal, eshade, etop,
                  grid, cell_start, cell_edges, hmax, tex, floor_tex, ceil_tex, bg_kind, bg_z, bg_lv, bg_add,
                  bg_rgb, fog_density, fog_rgb, rgb, depth, decal_px):
    """poses (B, 3); col_l (W,) left component per unit forward of each column ray; edges (E, 4) x0 y0 dx dy;
    enorm (E, 2) outward unit normals; elen, eheight (E,); etex (E,) texture slot; edecal (E,) decal slot or -1;
    eshade (E,) light factor; etop (E, 3) top colour; grid (5,) x0, y0, cell, nx, ny; cell_start (nx*ny+1,),
    cell_edges: CSR grid of edge ids; tex (NT, NL, S, S) uint32 mip stacks of packed RGB (r | g << 8 | b << 16); floor_tex, ceil_tex (NL, S, S);
    per background row (H,): bg_kind 0 floor / 1 ceiling / 2 sky, bg_z depth of the plane, bg_lv mip level,
    bg_add (H, 3) fog colour term, bg_rgb (H, 3) light x fog factor (floor/ceiling) or colour (sky).
    Writes frames b0..b1-1 of rgb (B, H, W, 3) uint8, depth (B, H, W) float32, decal_px (B, W, ND) int32.
    """
    grid_x0 = grid[0]
    grid_y0 = grid[1]
    grid_cell = grid[2]
    grid_nx = int(grid[3])
    grid_ny = int(grid[4])
    H = rgb.shape[1]
    W = rgb.shape[2]
    S = tex.shape[2]
    NL = tex.shape[1]
    mask = S - 1
    cy = H / 2.0
    inf = np.float32(np.inf)
    covered = np.zeros(H, np.bool_)
    hit_t = np.empty(MAX_HITS_PER_CELL)
    hit_s = np.empty(MAX_HITS_PER_CELL)
    hit_k = np.empty(MAX_HITS_PER_CELL, np.int64)
    for n in range(b0 * W, b1 * W):
        b = n // W
        w = n % W
        x = poses[b, 0]
        y = poses[b, 1]
        c = math.cos(poses[b, 2])
        s = math.sin(poses[b, 2])
        dl = col_l[w]
        dx = c - s * dl
        dy = s + c * dl
        covered[:] = False
        col = rgb[b, :, w]            # (H, 3) view of this column
        dcol = depth[b, :, w]
        lim = H                       # rows < lim are above every box painted so far
        # --- ray vs grid bounds (slab test)
        gx1 = grid_x0 + grid_nx * grid_cell
        gy1 = grid_y0 + grid_ny * grid_cell
        t0 = 0.0
        t1 = 1e30
        if abs(dx) > 1e-12:
            ta = (grid_x0 - x) / dx
            tb = (gx1 - x) / dx
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
        elif x < grid_x0 or x >= gx1:
            t1 = -1.0
        if abs(dy) > 1e-12:
            ta = (grid_y0 - y) / dy
            tb = (gy1 - y) / dy
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
        elif y < grid_y0 or y >= gy1:
            t1 = -1.0
        if t1 > t0:
            px = x + t0 * dx
            py = y + t0 * dy
            ix = min(max(int(math.floor((px - grid_x0) / grid_cell)), 0), grid_nx - 1)
            iy = min(max(int(math.floor((py - grid_y0) / grid_cell)), 0), grid_ny - 1)
            step_x = 1 if dx > 0 else -1
            step_y = 1 if dy > 0 else -1
            tmx, tdx = _dda_axis(x, dx, grid_x0, grid_cell, ix)
            tmy, tdy = _dda_axis(y, dy, grid_y0, grid_cell, iy)
            t_in = t0
            while True:
                t_out = min(tmx, tmy, t1)
                cell = iy * grid_nx + ix
                nh = 0
                for q in range(cell_start[cell], cell_start[cell + 1]):
                    k = cell_edges[q]
                    ex = edges[k, 2]
                    ey = edges[k, 3]
                    den = dx * ey - dy * ex
                    if abs(den) < 1e-12:
                        continue
                    wx = edges[k, 0] - x
                    wy = edges[k, 1] - y
                    t = (wx * ey - wy * ex) / den
                    if t < t_in or t >= t_out or t < 1e-3:
                        continue
                    sp = (wx * dy - wy * dx) / den
                    if sp < 0.0 or sp > 1.0:
                        continue
                    if nh < MAX_HITS_PER_CELL:
                        # insertion sort by t
                        j = nh
                        while j > 0 and hit_t[j - 1] > t:
                            hit_t[j] = hit_t[j - 1]
                            hit_s[j] = hit_s[j - 1]
                            hit_k[j] = hit_k[j - 1]
                            j -= 1
                        hit_t[j] = t
                        hit_s[j] = sp
                        hit_k[j] = k
                        nh += 1
                for m in range(nh):
                    if lim <= 0:
                        break
                    z = hit_t[m]
                    k = hit_k[m]
                    y_top = cy - focal * (eheight[k] - cam_h) / z
                    y_bot = cy + focal * cam_h / z
                    ra = int(math.ceil(y_top - 0.5))
                    rb = int(math.ceil(y_bot - 0.5))
                    if ra < 0:
                        ra = 0
                    if rb > lim:
                        rb = lim
                    if ra >= rb:
                        continue
                    fog_a = math.exp(-fog_density * z)
                    f0 = fog_rgb[0] * (1.0 - fog_a)
                    f1 = fog_rgb[1] * (1.0 - fog_a)
                    f2 = fog_rgb[2] * (1.0 - fog_a)
                    zf = np.float32(z)
                    for r in range(ra, rb):
                        dcol[r] = zf
                        covered[r] = True
                    front = dx * enorm[k, 0] + dy * enorm[k, 1] < 0.0
                    if not front:
                        c0 = _u8(etop[k, 0] * fog_a + f0)
                        c1 = _u8(etop[k, 1] * fog_a + f1)
                        c2 = _u8(etop[k, 2] * fog_a + f2)
                        for r in range(ra, rb):
                            col[r, 0] = c0
                            col[r, 1] = c1
                            col[r, 2] = c2
                    else:
                        dk = edecal[k]
                        kf = eshade[k] * fog_a
                        # texels per pixel, stretched by the obliqueness of the face
                        obl = max(abs(dx * enorm[k, 0] + dy * enorm[k, 1]) / math.sqrt(dx * dx + dy * dy), 0.1)
                        if dk >= 0:
                            u = min(int(hit_s[m] * S), S - 1)
                            fp = z * S / (focal * max(min(elen[k], eheight[k]), 1e-3) * obl)
                        else:
                            u = int(hit_s[m] * elen[k] * S) & mask
                            fp = z * S / (focal * obl)
                        lv = 0
                        while fp >= 2.0 and lv < NL - 1:
                            fp *= 0.5
                            lv += 1
                        texcol = tex[etex[k], lv, :, u]          # (S,) packed texel column
                        dh = z / focal                            # metres of wall per pixel row
                        hgt = cam_h + (cy - (ra + 0.5)) * dh
                        if dk >= 0:
                            vs = S / eheight[k]
                            for r in range(ra, rb):
                                v = min(max(int((eheight[k] - hgt) * vs), 0), S - 1)
                                t = texcol[v]
                                col[r, 0] = _u8((t & 255) * kf + f0)
                                col[r, 1] = _u8(((t >> 8) & 255) * kf + f1)
                                col[r, 2] = _u8(((t >> 16) & 255) * kf + f2)
                                hgt -= dh
                            decal_px[b, w, dk] += rb - ra
                        else:
                            for r in range(ra, rb):
                                v = int(BIG - hgt * S) & mask
                                t = texcol[v]
                                col[r, 0] = _u8((t & 255) * kf + f0)
                                col[r, 1] = _u8(((t >> 8) & 255) * kf + f1)
                                col[r, 2] = _u8(((t >> 16) & 255) * kf + f2)
                                hgt -= dh
                    if ra < lim:
                        lim = ra
                if lim <= 0:
                    break
                # can any box beyond t_out still show above lim?
                if hmax > cam_h:
                    y_best = cy - focal * (hmax - cam_h) / t_out
                else:
                    y_best = cy
                if int(math.ceil(y_best - 0.5)) >= lim:
                    break
                if t_out >= t1:
                    break
                t_in = t_out
                if tmx < tmy:
                    ix += step_x
                    tmx += tdx
                    if ix < 0 or ix >= grid_nx:
                        break
                else:
                    iy += step_y
                    tmy += tdy
                    if iy < 0 or iy >= grid_ny:
                        break
        # --- background: floor below the horizon, ceiling or sky above (per-row constants precomputed)
        xs = x * S + BIG
        ys = BIG - y * S
        for r in range(H):
            if covered[r]:
                continue
            dcol[r] = inf
            kind = bg_kind[r]
            if kind == 2:
                col[r, 0] = _u8(bg_rgb[r, 0])
                col[r, 1] = _u8(bg_rgb[r, 1])
                col[r, 2] = _u8(bg_rgb[r, 2])
                continue
            zs = bg_z[r] * S
            u = int(xs + zs * dx) & mask
            v = int(ys - zs * dy) & mask
            lv = bg_lv[r]
            t = floor_tex[lv, v, u] if kind == 0 else ceil_tex[lv, v, u]
            t0 = t & 255
            t1 = (t >> 8) & 255
            t2 = (t >> 16) & 255
            # bg_rgb holds light x fog, bg_add the fog colour term, for floor/ceiling rows
            col[r, 0] = _u8(t0 * bg_rgb[r, 0] + bg_add[r, 0])
            col[r, 1] = _u8(t1 * bg_rgb[r, 1] + bg_add[r, 1])
            col[r, 2] = _u8(t2 * bg_rgb[r, 2] + bg_add[r, 2])


@nb.njit(cache=True, fastmath=True, parallel=True)
def render_frames_parallel(n_chunks, poses, col_l, focal, cam_h, edges, enorm, elen, eheight, etex, edecal, eshade, etop,
                           grid, cell_start, cell_edges, hmax, tex, floor_tex, ceil_tex, bg_kind, bg_z, bg_lv,
                           bg_add, bg_rgb, fog_density, fog_rgb, rgb, depth, decal_px):
    """render_frames over all frames split into ``n_chunks`` runs across numba threads (else as render_frames)."""
    n_chunks = max(1, min(poses.shape[0], n_chunks))
    step = (poses.shape[0] + n_chunks - 1) // n_chunks
    for ch in nb.prange(n_chunks):
        b0 = ch * step
        b1 = min(poses.shape[0], b0 + step)
        render_frames(b0, b1, poses, col_l, focal, cam_h, edges, enorm, elen, eheight, etex, edecal, eshade,
                      etop, grid, cell_start, cell_edges, hmax, tex, floor_tex, ceil_tex, bg_kind, bg_z, bg_lv,
                      bg_add, bg_rgb, fog_density, fog_rgb, rgb, depth, decal_px)
