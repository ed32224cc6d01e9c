"""Driving a planned trajectory in the engine: each step teleports the player (``warp``, whole map units) and turns
it (exact degrees) in one tic; the pose the engine then reports is the pose recorded, and its frame is the one
returned. Turns are commanded from the engine's last reported angle (so rounding never accumulates).

``warp`` only takes whole map units (1/32 m), so the planned positions are first snapped to that lattice so that
every snapped step still keeps the paper's limit (<= ``max_step_m``): step t goes to the lattice point nearest the
plan among those within ``max_step_m`` of step t-1's point.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from esm_lit import geometry as geo
from esm_lit.doom.engine import DoomSession

#: Turns are commanded this much under the limit: the engine's angle steps are not exact to the last 0.01 degree.
TURN_MARGIN_DEG = 0.01


def snap_to_lattice(xy_units: np.ndarray, max_step_units: float) -> np.ndarray:
    """(T, 2) planned map points -> (T, 2) whole-unit points, each step at most ``max_step_units`` long: step t is
    the lattice point within ``max_step_units`` of step t-1's that is nearest the plan (so it never falls behind
    for good)."""
    r = int(math.floor(max_step_units))
    g = np.arange(-r, r + 1)
    offs = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    offs = offs[np.linalg.norm(offs, axis=1) <= max_step_units]
    out = np.empty(xy_units.shape, dtype=np.int64)
    prev = np.round(xy_units[0]).astype(np.int64)
    out[0] = prev
    for t in range(1, len(xy_units)):
        cand = prev + offs
        prev = cand[int(np.argmin(np.sum((cand - xy_units[t]) ** 2, axis=1)))]
        out[t] = prev
    return out


def drive(session: DoomSession, poses: np.ndarray, image_size: tuple[int, int], max_step_m: float,
          max_turn_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Drive planned world poses (T, 3) (m, m, rad) from a fresh episode. Returns (engine poses (T, 3) in the world
    frame, frames (T, H, W, 3) uint8 resized with INTER_AREA to ``image_size`` = (H, W), raw depth buffers
    (T, h, w) uint8 at the engine's resolution, floor heights under the player (T,) map units)."""
    session.restart()
    xy = snap_to_lattice(poses[:, :2] / geo.DOOM_UNIT_M, max_step_m / geo.DOOM_UNIT_M)
    H, W = image_size
    out_pose = np.empty((len(poses), 3), np.float64)
    floor_z = np.empty(len(poses), np.float64)
    frames = np.empty((len(poses), H, W, 3), np.uint8)
    depth = None
    lim = max_turn_deg - TURN_MARGIN_DEG
    prev = 0.0
    for t in range(len(poses)):
        target = math.degrees(poses[t, 2])
        if t > 0:                               # turn from the engine's last angle, within the limit
            target = prev + max(-lim, min(lim, (target - prev + 180.0) % 360.0 - 180.0))
        p, rgb, d = session.step_to(int(xy[t, 0]), int(xy[t, 1]), target)
        prev = float(p[2])
        if depth is None:
            depth = np.empty((len(poses),) + d.shape, np.uint8)
        out_pose[t] = geo.doom_to_world_pose(p[0], p[1], p[2])
        floor_z[t] = p[3]
        frames[t] = rgb if rgb.shape[:2] == (H, W) else cv2.resize(rgb, (W, H), interpolation=cv2.INTER_AREA)
        depth[t] = d
    return out_pose, frames, depth, floor_z
