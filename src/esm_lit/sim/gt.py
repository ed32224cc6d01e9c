"""Exact free-space ground truth from laser scans: egocentric current / accumulated maps and world-frame maps.

The free region of one scan is its *visibility polygon*: the union of the wedges between consecutive rays
``i, i+1``, each of radius ``min(range_i, range_{i+1})`` (both rays are free up to that distance, so a wedge never
reaches behind the nearer of the two surfaces). A map cell holds the fraction of its area seen free: the cell is
split into ``supersample x supersample`` sub-cells, a sub-cell is free when its centre lies inside the visibility
polygon of any scan of the window, and the cell value is the mean over its sub-cells (geometry.block_mean's
definition). 0 = unknown or occupied, 1 = all seen free; episodes store it x255 as uint8.

Accumulated maps are computed exactly from the scans (every scan polygon of the window is transformed into the
current frame and rasterised there), never by resampling earlier maps. The rasteriser is a numba even-odd filler
that XORs each polygon's edge crossings into a per-row toggle bitset, ORs the resulting inside masks into the
per-row bitset of the union, then counts bits per cell (``union_fraction``).

``free_fraction_map`` is the entry point for other sensors (e.g. scans derived from depth images): any poses,
ray angles and ranges.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from esm_lit import geometry as geo

_ALL = np.uint64(0xFFFFFFFFFFFFFFFF)


# ----------------------------------------------------------------------------------------------------------------
# Polygons
# ----------------------------------------------------------------------------------------------------------------
def _is_full_circle(angles: np.ndarray) -> bool:
    if angles.size < 3:
        return False
    step = float(np.median(np.diff(angles)))
    return abs(float(angles[-1] - angles[0]) + step - 2.0 * math.pi) < 0.5 * abs(step)


@numba.njit(cache=True)
def _build_polygons(poses, angles, r, hits, full_circle, verts, nverts):  # pragma: no cover - compiled
    K, R = r.shape
    n_w = R if full_circle else R - 1
    for k in range(K):
        px, py, th = poses[k, 0], poses[k, 1], poses[k, 2]
        c, s = math.cos(th), math.sin(th)
        n = 0
        if not full_circle:
            verts[k, 0, 0] = px
            verts[k, 0, 1] = py
            n = 1
        prev_edge = -2                                    # edge of the previous wedge's straight chord
        for i in range(n_w):
            i2 = i + 1 if i + 1 < R else 0
            same = hits[k, i] >= 0 and hits[k, i] == hits[k, i2]
            ra, rb = (r[k, i], r[k, i2]) if same else (min(r[k, i], r[k, i2]), min(r[k, i], r[k, i2]))
            ax, ay = ra * math.cos(angles[i]), ra * math.sin(angles[i])
            bx, by = rb * math.cos(angles[i2]), rb * math.sin(angles[i2])
            wax, way = px + c * ax - s * ay, py + s * ax + c * ay
            wbx, wby = px + c * bx - s * by, py + s * bx + c * by
            if same and prev_edge == hits[k, i]:
                n -= 1                                    # collinear with the previous chord: extend it
            elif n == 0 or verts[k, n - 1, 0] != wax or verts[k, n - 1, 1] != way:
                verts[k, n, 0] = wax
                verts[k, n, 1] = way
                n += 1
            verts[k, n, 0] = wbx
            verts[k, n, 1] = wby
            n += 1
            prev_edge = hits[k, i] if same else -2
        nverts[k] = n


def scan_polygons(poses: np.ndarray, angles: np.ndarray, ranges: np.ndarray, hits: np.ndarray | None = None,
                  full_circle: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Visibility polygons of scans in world coordinates.

    poses: (K, 3) scan origins and headings (world frame). angles: (R,) increasing agent-frame ray angles (rad).
    ranges: (K, R) metres (NaN or <= 0 = no information: that ray is treated as blocked at the sensor).
    hits: (K, R) int id of the surface each ray hit (-1 = none), e.g. ``laser.cast_rays``'s edge ids: two
    neighbouring rays on the same straight surface are joined by the exact chord (and runs of them by one chord);
    every other wedge gets radius ``min(range_i, range_{i+1})``. Without ``hits`` every wedge is a min-wedge.
    full_circle: the rays wrap around (default: inferred from ``angles`` spanning 2 pi).
    Returns (verts (K, V, 2) float64 world (x, y), nverts (K,) int64 vertices used per polygon).
    """
    poses = np.ascontiguousarray(np.asarray(poses, dtype=np.float64).reshape(-1, 3))
    angles = np.ascontiguousarray(np.asarray(angles, dtype=np.float64).reshape(-1))
    r = np.nan_to_num(np.asarray(ranges, dtype=np.float64).reshape(poses.shape[0], angles.size), nan=0.0)
    r = np.ascontiguousarray(np.maximum(r, 0.0))
    if hits is None:
        hits = np.full(r.shape, -1, dtype=np.int64)
    hits = np.ascontiguousarray(np.asarray(hits, dtype=np.int64).reshape(r.shape))
    if full_circle is None:
        full_circle = _is_full_circle(angles)
    V = 2 * angles.size + 1
    verts = np.empty((poses.shape[0], V, 2))
    nverts = np.empty(poses.shape[0], dtype=np.int64)
    _build_polygons(poses, angles, r, hits, bool(full_circle), verts, nverts)
    return verts, nverts


# ----------------------------------------------------------------------------------------------------------------
# The rasteriser (numba)
# ----------------------------------------------------------------------------------------------------------------
@numba.njit(cache=True, inline="always")
def _popcount(x):  # pragma: no cover - compiled
    x = x - ((x >> np.uint64(1)) & np.uint64(0x5555555555555555))
    x = (x & np.uint64(0x3333333333333333)) + ((x >> np.uint64(2)) & np.uint64(0x3333333333333333))
    x = (x + (x >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
    return int((x * np.uint64(0x0101010101010101)) >> np.uint64(56))


@numba.njit(cache=True, inline="always")
def _span_mask(b0, b1):  # pragma: no cover - compiled
    """Bits b0..b1 (inclusive, 0 <= b0 <= b1 <= 63)."""
    return (_ALL << np.uint64(b0)) & (_ALL >> np.uint64(63 - b1))


@numba.njit(cache=True)
def _fill_polygons(verts, nverts, p_lo, p_hi, A, n_rows, n_cols, bits, tog, xs, ys):  # pragma: no cover
    """OR the sub-cells whose centres lie inside polygons p_lo..p_hi-1 (transformed by A) into ``bits``.

    Even-odd fill by toggles: each edge crossing of row j (centre j + 0.5) at abscissa x flips columns
    ``c >= ceil(x - 0.5)`` (XOR of a one-word mask into ``tog``, cost per crossing, not per span); a prefix pass
    over the row's words then turns toggles into the inside mask. A sub-cell (c, j) is inside iff an odd number of
    crossings lie left of its centre: the same sets as sorting the crossings and filling spans between pairs.
    ``tog`` (n_rows, n_words) must be zero and is left zero; ``xs``, ``ys`` hold >= max(nverts) floats.
    """
    nw = bits.shape[1]
    tail = _ALL >> np.uint64(nw * 64 - n_cols)          # valid bits of the last word
    for p in range(p_lo, p_hi):
        nv = nverts[p]
        xmin, xmax, ymin, ymax = np.inf, -np.inf, np.inf, -np.inf
        for i in range(nv):
            wx, wy = verts[p, i, 0], verts[p, i, 1]
            x = A[0, 0] * wx + A[0, 1] * wy + A[0, 2]
            y = A[1, 0] * wx + A[1, 1] * wy + A[1, 2]
            xs[i] = x
            ys[i] = y
            xmin, xmax, ymin, ymax = min(xmin, x), max(xmax, x), min(ymin, y), max(ymax, y)
        # cull polygons that hold no sub-cell centre of the grid (rows/cols whose centre is in [lo, hi))
        if (math.ceil(ymax - 0.5) - 1 < 0 or math.ceil(ymin - 0.5) > n_rows - 1
                or math.ceil(xmax - 0.5) - 1 < 0 or math.ceil(xmin - 0.5) > n_cols - 1):
            continue
        jmin, jmax = n_rows, -1
        for i in range(nv):
            i2 = i + 1 if i + 1 < nv else 0
            x0, y0, x1, y1 = xs[i], ys[i], xs[i2], ys[i2]
            if y0 == y1:
                continue
            ylo, yhi = (y0, y1) if y0 < y1 else (y1, y0)
            j0 = max(int(math.ceil(ylo - 0.5)), 0)
            j1 = min(int(math.ceil(yhi - 0.5)) - 1, n_rows - 1)
            if j1 < j0:
                continue
            jmin = min(jmin, j0)
            jmax = max(jmax, j1)
            g = (x1 - x0) / (y1 - y0)
            for j in range(j0, j1 + 1):
                c = int(math.ceil(x0 + (j + 0.5 - y0) * g - 0.5))
                if c < n_cols:
                    if c < 0:
                        c = 0
                    tog[j, c >> 6] ^= _ALL << np.uint64(c & 63)
        # words that can hold a toggle: the polygon's column range (outside it the state is 0 at a row's ends)
        # (one column of slack each side: a crossing may round one ulp past the vertex range)
        w_lo = max(int(math.ceil(xmin - 0.5)) - 1, 0) >> 6
        w_hi = min(int(math.ceil(xmax - 0.5)) + 1, n_cols - 1) >> 6
        for j in range(jmin, jmax + 1):
            state = np.uint64(0)
            for w in range(w_lo, w_hi + 1):
                m = tog[j, w] ^ state
                tog[j, w] = 0
                if m != 0:
                    bits[j, w] |= m if w < nw - 1 else m & tail
                state = _ALL if (m >> np.uint64(63)) != 0 else np.uint64(0)


_BYTE_LO = np.uint64(0x5555555555555555)
_BYTE_2 = np.uint64(0x3333333333333333)
_BYTE_4 = np.uint64(0x0F0F0F0F0F0F0F0F)


@numba.njit(cache=True)
def _count_cells(bits, ss, n_cells_r, n_cells_c, out):  # pragma: no cover - compiled
    n_cols = n_cells_c * ss
    if ss == 8 and n_cols % 64 == 0:
        # one cell = one byte of a word: per-byte popcounts summed over the cell's 8 rows (<= 64 fits a byte)
        for r in range(n_cells_r):
            for w in range(bits.shape[1]):
                acc = np.uint64(0)
                for j in range(r * 8, r * 8 + 8):
                    x = bits[j, w]
                    if x != 0:
                        x = x - ((x >> np.uint64(1)) & _BYTE_LO)
                        x = (x & _BYTE_2) + ((x >> np.uint64(2)) & _BYTE_2)
                        acc += (x + (x >> np.uint64(4))) & _BYTE_4
                if acc != 0:
                    for b in range(8):
                        out[r, w * 8 + b] = (acc >> np.uint64(8 * b)) & np.uint64(0xFF)
    else:
        for j in range(bits.shape[0]):
            r = j // ss
            for w in range(bits.shape[1]):
                word = bits[j, w]
                if word == 0:
                    continue
                b_lo = w * 64
                b_hi = min(b_lo + 63, n_cols - 1)
                for c in range(b_lo // ss, b_hi // ss + 1):
                    b0 = max(c * ss, b_lo) - b_lo
                    b1 = min(c * ss + ss - 1, b_hi) - b_lo
                    if word == _ALL:
                        out[r, c] += b1 - b0 + 1
                    else:
                        out[r, c] += _popcount(word & _span_mask(b0, b1))
    inv = 1.0 / (ss * ss)
    for r in range(n_cells_r):
        for c in range(n_cells_c):
            out[r, c] *= inv


@numba.njit(cache=True)
def _union_range(verts, nverts, windows, affines, t0, t1, n_cells_r, n_cells_c, ss, out):  # pragma: no cover
    """Targets t0..t1-1, one after the other, with buffers allocated once."""
    n_rows = n_cells_r * ss
    n_cols = n_cells_c * ss
    nw = (n_cols + 63) // 64
    bits = np.empty((n_rows, nw), dtype=np.uint64)
    tog = np.zeros((n_rows, nw), dtype=np.uint64)
    nv = max(1, verts.shape[1])
    xs = np.empty(nv)
    ys = np.empty(nv)
    for t in range(t0, t1):
        bits[:] = 0
        _fill_polygons(verts, nverts, windows[t, 0], windows[t, 1], affines[t], n_rows, n_cols, bits, tog, xs, ys)
        _count_cells(bits, ss, n_cells_r, n_cells_c, out[t])


@numba.njit(cache=True, parallel=True)
def _union_parallel(verts, nverts, windows, affines, n_chunks, n_cells_r, n_cells_c, ss, out):  # pragma: no cover
    T = windows.shape[0]
    for i in numba.prange(n_chunks):
        _union_range(verts, nverts, windows, affines, i * T // n_chunks, (i + 1) * T // n_chunks, n_cells_r,
                     n_cells_c, ss, out)


def union_fraction(verts: np.ndarray, windows: np.ndarray, affines: np.ndarray, shape: tuple[int, int],
                   supersample: int, nverts: np.ndarray | None = None) -> np.ndarray:
    """Free fraction of each cell of T target grids: the share of its sub-cell centres inside the union of a range
    of polygons.

    verts: (P, V, 2) world polygon vertices (``nverts`` (P,) of each used; default all V).
    windows: (T, 2) int, target t uses polygons ``windows[t, 0] : windows[t, 1]``.
    affines: (T, 2, 3) world -> sub-cell (col, row) coordinates (geometry.world_to_map_affine /
    world_to_grid_affine).
    shape: (rows, cols) in cells; supersample: sub-cells per cell side. Returns (T, rows, cols) float32 in [0, 1].
    """
    verts = np.ascontiguousarray(verts, dtype=np.float64)
    if nverts is None:
        nverts = np.full(verts.shape[0], verts.shape[1], dtype=np.int64)
    windows = np.ascontiguousarray(windows, dtype=np.int64).reshape(-1, 2)
    affines = np.ascontiguousarray(affines, dtype=np.float64).reshape(-1, 2, 3)
    if affines.shape[0] != windows.shape[0]:
        raise ValueError(f"union_fraction: {affines.shape[0]} affines for {windows.shape[0]} windows")
    T = windows.shape[0]
    out = np.zeros((T, int(shape[0]), int(shape[1])), dtype=np.float32)
    nverts = np.ascontiguousarray(nverts, dtype=np.int64)
    threads = numba.get_num_threads()
    if T < 2 * threads or threads == 1:      # a serial kernel: no thread-pool launch for one agent / one frame
        _union_range(verts, nverts, windows, affines, 0, T, int(shape[0]), int(shape[1]), int(supersample), out)
    else:                                    # a few contiguous chunks per thread (buffers allocated per chunk)
        previous = numba.set_parallel_chunksize(1)     # chunks handed out dynamically: a busy core delays
        try:                                           # only the chunk it holds
            _union_parallel(verts, nverts, windows, affines, min(T, 16 * threads), int(shape[0]), int(shape[1]),
                            int(supersample), out)
        finally:
            numba.set_parallel_chunksize(previous)
    return out


# ----------------------------------------------------------------------------------------------------------------
# Public maps
# ----------------------------------------------------------------------------------------------------------------
def free_fraction_map(poses: np.ndarray, angles: np.ndarray, ranges: np.ndarray, target_pose: np.ndarray,
                      size: int = 32, extent: float = 7.68, supersample: int = 8, hits: np.ndarray | None = None,
                      full_circle: bool | None = None) -> np.ndarray:
    """Egocentric free-fraction map of the union of K scans, in the frame of ``target_pose``.

    poses: (K, 3) scan poses (world x, y, theta); angles: (R,) increasing ray angles in the scan frame (rad,
    0 = forward, + = left); ranges: (K, R) metres (NaN / <= 0 = no return information, the ray is ignored);
    target_pose: (3,) the frame of the map (agent at the centre, forward up, geometry.py); size: cells per side;
    extent: metres per side; hits: optional (K, R) surface ids (see ``scan_polygons``). Returns (size, size)
    float32 in [0, 1]. Rays that hit nothing should carry the sensor's maximum range (space up to it was seen free).

    >>> import numpy as np
    >>> ang = np.linspace(-np.pi, np.pi, 720, endpoint=False)
    >>> m = free_fraction_map(np.zeros((1, 3)), ang, np.full((1, 720), 1.0), np.zeros(3), 32, 7.68)
    >>> round(float(m.sum()) * 0.24 ** 2, 1)   # a disc of radius 1 m: pi m^2
    3.1
    """
    _check_map(size, extent, supersample)
    verts, nverts = scan_polygons(poses, angles, ranges, hits, full_circle)
    A = geo.world_to_map_affine(np.asarray(target_pose, dtype=np.float64)[None], size, extent / size, supersample)
    return union_fraction(verts, np.array([[0, verts.shape[0]]]), A, (size, size), supersample, nverts)[0]


def _check_map(size: int, extent: float, supersample: int) -> None:
    if int(size) != size or size < 1:
        raise ValueError(f"maps.size must be a positive integer, got {size}")
    if not extent > 0:
        raise ValueError(f"maps.extent_m must be > 0, got {extent}")
    if int(supersample) != supersample or supersample < 1:
        raise ValueError(f"maps.supersample must be a positive integer, got {supersample}")


def sliding_windows(T: int, window: int) -> np.ndarray:
    """(T, 2) [lo, hi) of the last ``window`` steps ending at each step t: ``[max(0, t-window+1), t+1)``."""
    t = np.arange(T)
    return np.stack([np.maximum(0, t - window + 1), t + 1], axis=1)


def fixed_start_windows(starts: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Windows growing from fixed starts: for each start s and j < length, polygons [s, s+j] in the frame of s+j.
    Returns (windows (W*length, 2), target steps (W*length,))."""
    s = np.repeat(np.asarray(starts, dtype=np.int64), length)
    j = np.tile(np.arange(length), len(starts))
    return np.stack([s, s + j + 1], axis=1), s + j


def egocentric_maps(polys: tuple[np.ndarray, np.ndarray], poses: np.ndarray, windows: np.ndarray,
                    targets: np.ndarray, size: int, extent: float, supersample: int = 8) -> np.ndarray:
    """Free-fraction maps of polygon ranges ``windows`` (M, 2) in the frames of ``poses[targets]`` (M,).
    polys: (verts, nverts) from ``scan_polygons`` for the T steps; poses (T, 3). Returns (M, size, size) float32."""
    _check_map(size, extent, supersample)
    A = geo.world_to_map_affine(np.asarray(poses)[np.asarray(targets)], size, extent / size, supersample)
    return union_fraction(polys[0], windows, A, (size, size), supersample, polys[1])


def global_grid(bounds: tuple[float, float, float, float], cell: float) -> tuple[tuple[float, float], tuple[int, int]]:
    """World-map ``origin`` (top-left corner x0, y0) and ``shape`` (H, W) covering bounds (xmin, ymin, xmax, ymax)."""
    xmin, ymin, xmax, ymax = bounds
    W = int(math.ceil((xmax - xmin) / cell))
    H = int(math.ceil((ymax - ymin) / cell))
    return (float(xmin), float(ymin + H * cell)), (H, W)


def world_free_map(polys: tuple[np.ndarray, np.ndarray], origin: tuple[float, float], shape: tuple[int, int],
                   cell: float, supersample: int = 4, steps: list[int] | None = None) -> np.ndarray:
    """World-frame free fraction of the union of all polygons ``(verts (P, V, 2), nverts (P,))``: (H, W) float32
    in geometry's world-map indexing (origin = top-left corner, rows go south). ``steps`` [t1, ...]: instead the
    maps (K, H, W) of the unions of polygons [0, t_k) (what was seen in the first t_k steps)."""
    A = geo.world_to_grid_affine(origin, cell, supersample)
    if steps is None:
        return union_fraction(polys[0], np.array([[0, polys[0].shape[0]]]), A, shape, supersample, polys[1])[0]
    wins = np.array([[0, min(int(t), polys[0].shape[0])] for t in steps], dtype=np.int64).reshape(-1, 2)
    return union_fraction(polys[0], wins, np.repeat(np.asarray(A)[None], len(wins), 0), shape, supersample, polys[1])


def occupancy_fraction(corners: np.ndarray, origin: tuple[float, float], shape: tuple[int, int], cell: float,
                       supersample: int = 4) -> np.ndarray:
    """Fraction of each world-map cell covered by box footprints (S, 4, 2) (World.box_corners()): (H, W) float32."""
    c = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    return world_free_map((c, np.full(c.shape[0], 4, dtype=np.int64)), origin, shape, cell, supersample)


def to_uint8(a: np.ndarray) -> np.ndarray:
    """Free fraction in [0, 1] -> the episode format's uint8 x255 (rounded)."""
    return np.clip(np.rint(np.asarray(a, dtype=np.float32) * 255.0), 0, 255).astype(np.uint8)
