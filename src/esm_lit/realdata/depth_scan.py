"""Laser-like scans from depth images, and the free-space maps of those scans.

A depth pixel (z-depth along the optical axis, metres) is back-projected with the intrinsics K and the camera's
world pose into a world point; points whose height lies in a band are obstacles. Per bearing bin (agent frame,
0 = forward, + = left, bins centred on ``angles``) the nearest obstacle's horizontal distance is that ray's
range. A bin with no obstacle point gets NaN (nothing seen: no free space is claimed); a range beyond
``max_range`` is clipped to ``max_range`` (free up to there, as a laser with no return within range).
The maps come from sim/gt.py (``scan_polygons`` + ``egocentric_maps``), exactly as the simulator's laser GT.

Pixel convention: pixel (row i, col j) has its centre at continuous image coordinates (j + 0.5, i + 0.5), the
coordinates K maps camera rays to (the simulator's Renderer uses the same).
"""
from __future__ import annotations

import numpy as np

from esm_lit.sim import gt


def backproject(depth: np.ndarray, K: np.ndarray, R_cw: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """World points of every pixel. depth (H, W) metres (NaN = missing); K (3, 3); R_cw (3, 3) camera->world
    rotation (camera x right, y down, z forward); centre (3,) camera position. Returns (H, W, 3) (NaN if missing)."""
    H, W = depth.shape
    jj, ii = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    pix = np.stack([jj, ii, np.ones_like(jj)], axis=-1)                 # (H, W, 3)
    rays = pix @ np.linalg.inv(K).T                                      # z component = 1
    d = np.where(np.isfinite(depth), depth, np.nan)[..., None]
    with np.errstate(invalid="ignore"):
        return (rays * d) @ R_cw.T + centre


def depth_to_scan(depth: np.ndarray, K: np.ndarray, R_cw: np.ndarray, centre: np.ndarray, heading: float,
                  angles: np.ndarray, band: tuple[float, float], max_range: float) -> np.ndarray:
    """One scan from one depth image. band: (lo, hi) obstacle heights in metres *relative to the camera centre*
    (world z up). angles: (R,) evenly spaced increasing bin centres (rad). Returns ranges (R,) float32."""
    P = backproject(depth, K, R_cw, centre).reshape(-1, 3)
    dz = P[:, 2] - centre[2]
    ok = np.isfinite(P).all(axis=1) & (dz >= band[0]) & (dz <= band[1])
    dx, dy = P[ok, 0] - centre[0], P[ok, 1] - centre[1]
    c, s = np.cos(heading), np.sin(heading)
    f, l = c * dx + s * dy, -s * dx + c * dy
    rng = np.hypot(f, l)
    step = float(angles[1] - angles[0])
    idx = np.rint((np.arctan2(l, f) - angles[0]) / step).astype(np.int64)
    keep = (idx >= 0) & (idx < angles.size) & (f > 0)
    out = np.full(angles.size, np.inf)
    np.minimum.at(out, idx[keep], rng[keep])
    out = np.where(np.isinf(out), np.nan, np.minimum(out, max_range))
    # bins finer than a pixel get no point of their own: fill NaN runs up to one pixel wide (at the image centre)
    # that have valid bins on both sides with the nearer of the two ranges
    gap = int(np.ceil((1.0 / K[0, 0]) / step))
    return fill_narrow_gaps(out, gap).astype(np.float32)


def fill_narrow_gaps(r: np.ndarray, max_gap: int) -> np.ndarray:
    """Fill runs of at most ``max_gap`` NaNs in a scan (R,) bounded by valid values on both sides with the smaller
    bounding value; longer runs and runs at either end stay NaN."""
    r = np.array(r, dtype=np.float64)
    bad = np.isnan(r)
    i, n = 0, r.size
    while i < n:
        if not bad[i]:
            i += 1
            continue
        j = i
        while j < n and bad[j]:
            j += 1
        if i > 0 and j < n and j - i <= max_gap:
            r[i:j] = min(r[i - 1], r[j])
        i = j
    return r


def maps_from_scans(poses: np.ndarray, angles: np.ndarray, ranges: np.ndarray, size: int, extent: float,
                    accum_window: int, window_starts: np.ndarray | None = None,
                    supersample: int = 8, hits: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Episode GT maps of scans (K = T steps): local_map (T, N, N), accum_map (T, N, N) over the last
    ``accum_window`` steps, and with ``window_starts`` window_accum (W, accum_window, N, N), all uint8 x255.
    hits: optional (T, R) surface ids of a simulated laser (exact chords, see ``gt.scan_polygons``)."""
    T = poses.shape[0]
    polys = gt.scan_polygons(poses, angles, ranges, hits)
    t = np.arange(T)
    out = {"local_map": gt.egocentric_maps(polys, poses, np.stack([t, t + 1], 1), t, size, extent, supersample),
           "accum_map": gt.egocentric_maps(polys, poses, gt.sliding_windows(T, accum_window), t, size, extent,
                                           supersample)}
    if window_starts is not None and len(window_starts):
        win, tgt = gt.fixed_start_windows(np.asarray(window_starts), accum_window)
        wa = gt.egocentric_maps(polys, poses, win, tgt, size, extent, supersample)
        out["window_accum"] = wa.reshape(len(window_starts), accum_window, size, size)
    return {k: gt.to_uint8(v) for k, v in out.items()}
