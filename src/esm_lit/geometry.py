"""Every coordinate convention of esm_lit, in one place.

Nothing else in the code base may define a frame, an angle sign, a map index or an affine matrix; import them
from here. docs/conventions.md explains the same conventions with pictures.

Frames
------
* **World frame**: metres, x east, y north, angles counter-clockwise from +x, radians.
* **Pose** ``(x, y, theta)``: the agent's position in the world and its heading (the direction it looks).
* **Agent (egocentric) frame**: origin at the agent, ``+f`` forward (the viewing direction), ``+l`` to the left.
  A point ``(f, l)`` in the agent frame of pose ``(x, y, theta)`` is at
  ``(x + f cos theta - l sin theta, y + f sin theta + l cos theta)`` in the world.

Egomotion
---------
* The paper's egomotion ``A = (theta, d, l)``: move distance ``d >= 0`` metres in direction ``l`` (radians, relative to
  the heading at ``t-1``: 0 = forward, +pi/2 = left), then turn by ``theta`` radians (+ = counter-clockwise = left).
* Its SE(2) form is the relative pose ``delta = (dx, dy, dtheta)`` of pose ``t`` expressed in the agent frame of pose
  ``t-1``: ``dx = d cos l``, ``dy = d sin l``, ``dtheta = theta``. ``pose_t = compose(pose_{t-1}, delta_t)``.
* Episodes store ``delta`` per step, row 0 being the identity (no motion before the first frame).
* Paper limits per 0.25 s step: ``|theta| <= 10 deg`` and ``d <= 0.1 m``.

Egocentric maps
---------------
* An egocentric map is an ``(N, N)`` array (row, col) of cells of side ``cell`` metres, spanning ``N * cell`` metres.
* The agent sits at the map centre (the corner shared by the four central cells when N is even).
* Forward is up (decreasing row); the agent's left is image-left (decreasing col).
* Continuous map coordinates ``(u, v)`` are (row, col) in cell units measured from the top-left map corner, so cell
  ``(r, c)`` covers ``[r, r+1) x [c, c+1)`` and has its centre at ``(r + 0.5, c + 0.5)``.
  ``u = N/2 - f/cell``, ``v = N/2 - l/cell``.

World (allocentric) maps
------------------------
* A world map is an ``(H, W)`` array with cell side ``cell`` metres; ``origin = (x0, y0)`` is the world position of
  its top-left corner. Rows go south (decreasing y), columns east: ``u = (y0 - y)/cell``, ``v = (x - x0)/cell``.

Warping (spatial transformer)
-----------------------------
* ``warp_matrix(delta, extent)`` gives the 2x3 ``theta`` for ``torch.nn.functional.affine_grid`` with
  ``align_corners=False`` that resamples an egocentric map of step ``t-1`` into the frame of step ``t``.
  ``grid_sample(mode='bilinear', padding_mode='zeros', align_corners=False)`` must be used with it (``warp_map``).
* The authors' stnbhwd matrices (``align_corners=True``, (row, col) ordering) convert with ``stnbhwd_to_torch``.

Rasteriser affines
------------------
* ``world_to_map_affine`` / ``world_to_grid_affine``: 2x3 numpy matrices taking world ``(x, y, 1)`` to the
  ``(col, row)`` of egocentric / world map sub-cells (supersampled ``agent_to_map`` / ``world_to_grid``).
"""
from __future__ import annotations

import math
from typing import Union

import numpy as np
import torch
import torch.nn.functional as F

ArrayLike = Union[np.ndarray, "torch.Tensor", list, tuple]

#: Paper limits per 0.25 s step (Sec. IV).
MAX_TURN_RAD: float = math.radians(10.0)
MAX_STEP_M: float = 0.1
STEP_SECONDS: float = 0.25

#: Doom (ViZDoom) map units in metres: 1 unit = 1/32 m (the player is 56 units = 1.75 m tall, eyes at 41 units).
#: Doom's map frame is the world frame scaled: x east, y north, angles in degrees counter-clockwise from +x.
DOOM_UNIT_M: float = 1.0 / 32.0


def doom_to_world_pose(x_units: ArrayLike, y_units: ArrayLike, angle_deg: ArrayLike) -> np.ndarray:
    """Doom position (map units) and angle (degrees CCW from +x) -> world pose(s) (..., 3) (m, m, rad in [-pi, pi))."""
    x, y = np.asarray(x_units, np.float64) * DOOM_UNIT_M, np.asarray(y_units, np.float64) * DOOM_UNIT_M
    return np.stack(np.broadcast_arrays(x, y, wrap_angle(np.radians(np.asarray(angle_deg, np.float64)))), axis=-1)


# ----------------------------------------------------------------------------------------------------------------
# Angles and SE(2) poses (numpy, float64). Shapes: (..., 3) for poses and relative poses.
# ----------------------------------------------------------------------------------------------------------------
def wrap_angle(a: ArrayLike) -> np.ndarray:
    """Wrap radians to [-pi, pi)."""
    a = np.asarray(a, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _single_pose(a) -> bool:
    """a is one float64 pose as an ndarray of shape (3,) or (1, 3) (the streaming hot path)."""
    return type(a) is np.ndarray and a.dtype == np.float64 and a.shape in ((3,), (1, 3))


def compose(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """SE(2) composition ``a ∘ b``: pose ``b`` (given in the frame of ``a``) expressed in ``a``'s parent frame.

    a, b: (..., 3) as (x, y, theta); broadcast. Returns (..., 3) with theta wrapped to [-pi, pi).
    """
    if _single_pose(a) and _single_pose(b):  # the same float64 operations on Python floats (bit-identical)
        (ax, ay, at), (bx, by, bt) = a.reshape(3).tolist(), b.reshape(3).tolist()
        c, s = math.cos(at), math.sin(at)
        out = np.array([ax + c * bx - s * by, ay + s * bx + c * by, (at + bt + np.pi) % (2.0 * np.pi) - np.pi])
        return out.reshape(1, 3) if a.ndim == 2 or b.ndim == 2 else out
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    th = wrap_angle(a[..., 2] + b[..., 2])
    return np.stack([x, y, th], axis=-1)


def invert(a: ArrayLike) -> np.ndarray:
    """SE(2) inverse: ``compose(a, invert(a)) == identity``. a: (..., 3)."""
    a = np.asarray(a, dtype=np.float64)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -(c * a[..., 0] + s * a[..., 1])
    y = -(-s * a[..., 0] + c * a[..., 1])
    return np.stack([x, y, wrap_angle(-a[..., 2])], axis=-1)


def relative(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Pose ``b`` expressed in the frame of pose ``a`` (``invert(a) ∘ b``). a, b: (..., 3)."""
    return compose(invert(a), b)


def integrate(deltas: ArrayLike, start: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Integrate per-step relative poses into poses.

    deltas: (T, 3) with ``deltas[t]`` the motion from step t-1 to t (``deltas[0]`` moves from ``start`` to pose 0).
    Returns poses (T, 3) with ``poses[t] = compose(poses[t-1], deltas[t])``.
    """
    deltas = np.asarray(deltas, dtype=np.float64).reshape(-1, 3)
    out = np.empty_like(deltas)
    p = np.asarray(start, dtype=np.float64)
    for t in range(deltas.shape[0]):
        p = compose(p, deltas[t])
        out[t] = p
    return out


def deltas_from_poses(poses: ArrayLike) -> np.ndarray:
    """Per-step relative poses from a pose sequence (T, 3); row 0 is the identity. Inverse of ``integrate``."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    out = np.zeros_like(poses)
    if poses.shape[0] > 1:
        out[1:] = relative(poses[:-1], poses[1:])
    return out


# ----------------------------------------------------------------------------------------------------------------
# The paper's egomotion A = (theta, d, l)
# ----------------------------------------------------------------------------------------------------------------
def egomotion_to_delta(A: ArrayLike) -> np.ndarray:
    """Paper egomotion ``(theta, d, l)`` (..., 3) -> relative pose ``(dx, dy, dtheta)`` (..., 3).

    The move happens along direction ``l`` of the heading at t-1, then the agent turns by ``theta``.
    """
    A = np.asarray(A, dtype=np.float64)
    th, d, l = A[..., 0], A[..., 1], A[..., 2]
    return np.stack([d * np.cos(l), d * np.sin(l), wrap_angle(th)], axis=-1)


def delta_to_egomotion(delta: ArrayLike) -> np.ndarray:
    """Relative pose ``(dx, dy, dtheta)`` (..., 3) -> paper egomotion ``(theta, d, l)`` with d >= 0, l in [-pi, pi).

    For a pure rotation (d = 0) the direction l is 0.
    """
    delta = np.asarray(delta, dtype=np.float64)
    d = np.hypot(delta[..., 0], delta[..., 1])
    l = np.where(d > 0, np.arctan2(delta[..., 1], delta[..., 0]), 0.0)
    return np.stack([wrap_angle(delta[..., 2]), d, wrap_angle(l)], axis=-1)


def check_egomotion_limits(delta: ArrayLike, max_turn: float = MAX_TURN_RAD, max_step: float = MAX_STEP_M,
                           tol: float = 1e-9) -> None:
    """Raise ValueError naming the first step that exceeds the per-step limits. delta: (T, 3)."""
    delta = np.asarray(delta, dtype=np.float64).reshape(-1, 3)
    turn = np.abs(wrap_angle(delta[:, 2]))
    step = np.hypot(delta[:, 0], delta[:, 1])
    bad = np.nonzero((turn > max_turn + tol) | (step > max_step + tol))[0]
    if bad.size:
        t = int(bad[0])
        raise ValueError(
            f"egomotion at step {t} exceeds the limits: turn {math.degrees(turn[t]):.3f} deg "
            f"(max {math.degrees(max_turn):.3f}), step {step[t]:.4f} m (max {max_step:.4f})")


# ----------------------------------------------------------------------------------------------------------------
# Points between frames. points: (..., 2)
# ----------------------------------------------------------------------------------------------------------------
def agent_to_world(pose: ArrayLike, points: ArrayLike) -> np.ndarray:
    """Agent-frame points ``(f, l)`` (..., 2) of ``pose`` (3,) -> world ``(x, y)`` (..., 2)."""
    pose = np.asarray(pose, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.stack([pose[0] + c * p[..., 0] - s * p[..., 1], pose[1] + s * p[..., 0] + c * p[..., 1]], axis=-1)


def world_to_agent(pose: ArrayLike, points: ArrayLike) -> np.ndarray:
    """World points ``(x, y)`` (..., 2) -> agent-frame ``(f, l)`` (..., 2) of ``pose`` (3,)."""
    pose = np.asarray(pose, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = p[..., 0] - pose[0], p[..., 1] - pose[1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


# ----------------------------------------------------------------------------------------------------------------
# Egocentric map <-> agent frame
# ----------------------------------------------------------------------------------------------------------------
def agent_to_map(points: ArrayLike, size: int, cell: float) -> np.ndarray:
    """Agent-frame points ``(f, l)`` metres (..., 2) -> continuous egocentric map coords ``(u, v)`` (..., 2).

    ``floor(u), floor(v)`` is the (row, col) of the cell holding the point (inside when in [0, size)).
    """
    p = np.asarray(points, dtype=np.float64)
    return np.stack([size / 2.0 - p[..., 0] / cell, size / 2.0 - p[..., 1] / cell], axis=-1)


def map_to_agent(uv: ArrayLike, size: int, cell: float) -> np.ndarray:
    """Continuous egocentric map coords ``(u, v)`` (..., 2) -> agent-frame ``(f, l)`` metres (..., 2)."""
    uv = np.asarray(uv, dtype=np.float64)
    return np.stack([(size / 2.0 - uv[..., 0]) * cell, (size / 2.0 - uv[..., 1]) * cell], axis=-1)


def cell_centres_agent(size: int, cell: float, supersample: int = 1) -> np.ndarray:
    """Agent-frame ``(f, l)`` of the (sub)cell centres of an egocentric map.

    Returns (size*s, size*s, 2) where ``s = supersample``: each cell split into s x s sub-cells (for free-fraction
    rasterisation; average back with ``block_mean``).
    """
    n = size * supersample
    c = (np.arange(n, dtype=np.float64) + 0.5) / supersample
    uu, vv = np.meshgrid(c, c, indexing="ij")
    return map_to_agent(np.stack([uu, vv], axis=-1), size, cell)


def block_mean(a: np.ndarray, factor: int) -> np.ndarray:
    """Average non-overlapping factor x factor blocks of the last two axes: (..., H*f, W*f) -> (..., H, W)."""
    if factor == 1:
        return a
    *lead, h, w = a.shape
    return a.reshape(*lead, h // factor, factor, w // factor, factor).mean(axis=(-3, -1))


# ----------------------------------------------------------------------------------------------------------------
# World map <-> world frame
# ----------------------------------------------------------------------------------------------------------------
def world_to_grid(points: ArrayLike, origin: ArrayLike, cell: float) -> np.ndarray:
    """World ``(x, y)`` (..., 2) -> continuous world-map coords ``(u, v)`` = (row, col), origin = top-left corner."""
    p = np.asarray(points, dtype=np.float64)
    x0, y0 = float(origin[0]), float(origin[1])
    return np.stack([(y0 - p[..., 1]) / cell, (p[..., 0] - x0) / cell], axis=-1)


def grid_to_world(uv: ArrayLike, origin: ArrayLike, cell: float) -> np.ndarray:
    """Continuous world-map coords ``(u, v)`` (..., 2) -> world ``(x, y)`` (..., 2)."""
    uv = np.asarray(uv, dtype=np.float64)
    x0, y0 = float(origin[0]), float(origin[1])
    return np.stack([x0 + uv[..., 1] * cell, y0 - uv[..., 0] * cell], axis=-1)


def world_grid_cell_centres(shape: tuple[int, int], origin: ArrayLike, cell: float) -> np.ndarray:
    """World ``(x, y)`` of every cell centre of an (H, W) world map: (H, W, 2)."""
    h, w = shape
    uu, vv = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    return grid_to_world(np.stack([uu, vv], axis=-1), origin, cell)


# ----------------------------------------------------------------------------------------------------------------
# Affine maps world (x, y, 1) -> map (col, row), for rasterisers (numpy). Output order is (col, row) = (v, u): the
# (x-like, y-like) order of a scan-line filler; ``supersample`` s scales to sub-cells of side cell / s.
# ----------------------------------------------------------------------------------------------------------------
def world_to_map_affine(poses: ArrayLike, size: int, cell: float, supersample: int = 1) -> np.ndarray:
    """(T, 2, 3) affine maps world ``(x, y, 1)`` -> egocentric sub-cell ``(col, row) = (v * s, u * s)`` of the maps
    of ``poses`` (T, 3), with ``(u, v) = agent_to_map(world_to_agent(pose, p), size, cell)`` and s = supersample."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    k = supersample / cell
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    # f = c dx + s dy, l = -s dx + c dy ; u = N/2 - f/cell ; v = N/2 - l/cell
    A = np.empty((p.shape[0], 2, 3))
    A[:, 0, 0], A[:, 0, 1] = s * k, -c * k                        # col = s*(N/2) - l*k
    A[:, 1, 0], A[:, 1, 1] = -c * k, -s * k                       # row = s*(N/2) - f*k
    half = size / 2.0 * supersample
    A[:, 0, 2] = half - (A[:, 0, 0] * p[:, 0] + A[:, 0, 1] * p[:, 1])
    A[:, 1, 2] = half - (A[:, 1, 0] * p[:, 0] + A[:, 1, 1] * p[:, 1])
    return A


def world_to_grid_affine(origin: ArrayLike, cell: float, supersample: int = 1) -> np.ndarray:
    """(1, 2, 3) affine map world ``(x, y, 1)`` -> world-map sub-cell ``(col, row) = (v * s, u * s)`` with
    ``(u, v) = world_to_grid(p, origin, cell)`` and s = supersample."""
    k = supersample / cell
    return np.array([[[k, 0.0, -float(origin[0]) * k], [0.0, -k, float(origin[1]) * k]]])


# ----------------------------------------------------------------------------------------------------------------
# Spatial transformer matrices (torch)
# ----------------------------------------------------------------------------------------------------------------
def warp_matrix(delta: ArrayLike, extent: float | ArrayLike) -> torch.Tensor:
    """2x3 ``affine_grid`` matrices that move egocentric maps from step t-1 into the frame of step t.

    delta: (B, 3) or (3,) relative poses ``(dx, dy, dtheta)`` of step t in the frame of t-1 (metres, radians),
        numpy or torch (gradients flow for torch input).
    extent: side of the map in metres (``size * cell``), a float or (B,).
    Returns (B, 2, 3) float32 (or the input tensor's dtype) for ``affine_grid(..., align_corners=False)``.

    Derivation: an output pixel with normalised coords (xn, yn) (x = col, y = row, in [-1, 1]) is the agent-frame
    point f = -yn*h, l = -xn*h of step t (h = extent/2); in frame t-1 it is R(dtheta)(f, l) + (dx, dy), whose
    normalised coords give xn' = cos*xn + sin*yn - dy/h and yn' = -sin*xn + cos*yn - dx/h.
    """
    if isinstance(delta, torch.Tensor):
        d = delta
        if not d.is_floating_point():
            d = d.double()
    else:
        d = torch.as_tensor(np.asarray(delta, dtype=np.float64))
    squeeze = d.ndim == 1
    d = d.reshape(-1, 3)
    h = torch.as_tensor(extent, dtype=d.dtype, device=d.device).reshape(-1) / 2.0
    c, s = torch.cos(d[:, 2]), torch.sin(d[:, 2])
    row0 = torch.stack([c, s, -d[:, 1] / h], dim=-1)
    row1 = torch.stack([-s, c, -d[:, 0] / h], dim=-1)
    theta = torch.stack([row0, row1], dim=1)
    if not isinstance(delta, torch.Tensor):
        theta = theta.float()
    return theta[0:1] if squeeze else theta


def warp_map(maps: torch.Tensor, delta: ArrayLike, extent: float | ArrayLike) -> torch.Tensor:
    """Spatial transformer S(m_{t-1}, A_t): resample egocentric maps of step t-1 into the frame of step t.

    maps: (B, C, N, N) or (B, N, N); delta: (B, 3) relative poses; extent: map side in metres.
    Bilinear, zero padding (what leaves the map is lost, what enters is 0). Returns the input's shape.
    """
    squeeze = maps.ndim == 3
    x = maps.unsqueeze(1) if squeeze else maps
    theta = warp_matrix(delta, extent).to(device=x.device, dtype=x.dtype)
    if theta.shape[0] == 1 and x.shape[0] > 1:
        theta = theta.expand(x.shape[0], 2, 3)
    grid = F.affine_grid(theta, list(x.shape), align_corners=False)
    out = F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return out.squeeze(1) if squeeze else out


def window_to_grid_matrix(pose: ArrayLike, origin: ArrayLike, cell: float, grid_shape: tuple[int, int],
                          window_shape: tuple[int, int]) -> torch.Tensor:
    """``affine_grid`` matrices (align_corners=False) that sample an egocentric window out of a world map.

    The window is an (h, w) egocentric map of cell ``cell`` centred on the agent at ``pose`` (forward up, left
    image-left); the world map (H, W) = ``grid_shape`` has its top-left corner at ``origin`` (rows south, cell
    ``cell``). ``grid_sample(world, affine_grid(theta, (B, C, h, w)))`` then gives the window.
    pose: (3,) or (B, 3). Returns (B, 2, 3) float64.

    Derivation: window normalised (xn, yn) is the agent point f = -yn*h*cell/2, l = -xn*w*cell/2; the world point
    (px + c f - s l, py + s f + c l) has world-map normalised coords Xn = 2(x - x0)/(cell W) - 1,
    Yn = 2(y0 - y)/(cell H) - 1, which is affine in (xn, yn) with the matrix below.
    """
    H, W = grid_shape
    h, w = window_shape
    x0, y0 = float(origin[0]), float(origin[1])
    if _single_pose(pose):  # the same float64 operations on Python floats (bit-identical)
        px, py, pt = pose.reshape(3).tolist()
        c, s = math.cos(pt), math.sin(pt)
        bx = 2.0 * (px - x0) / (cell * W) - 1.0
        by = 2.0 * (y0 - py) / (cell * H) - 1.0
        return torch.from_numpy(np.array([[[s * w / W, -c * h / W, bx], [c * w / H, s * h / H, by]]]))
    p = np.asarray(pose, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    bx = 2.0 * (p[:, 0] - x0) / (cell * W) - 1.0
    by = 2.0 * (y0 - p[:, 1]) / (cell * H) - 1.0
    theta = np.stack([np.stack([s * w / W, -c * h / W, bx], -1), np.stack([c * w / H, s * h / H, by], -1)], 1)
    return torch.as_tensor(theta)


def grid_to_window_matrix(pose: ArrayLike, origin: ArrayLike, cell: float, grid_shape: tuple[int, int],
                          window_shape: tuple[int, int]) -> torch.Tensor:
    """Inverse of ``window_to_grid_matrix``: (B, 2, 3) float64 matrices that sample the egocentric window at the
    cells of the world map (``affine_grid(theta, (B, C, H, W))``), for splatting a local map into a world map."""
    return affine_inverse(window_to_grid_matrix(pose, origin, cell, grid_shape, window_shape))


def affine_inverse(theta: torch.Tensor) -> torch.Tensor:
    """(B, 2, 3) affine maps [A | t] -> their inverses [A^-1 | -A^-1 t] (closed-form 2x2 inverse in float64; a
    Python loop, cheaper than ``torch.linalg.inv`` for the batch-1 streaming step). Returns float64."""
    rows = []
    for (a, b, t0), (c, d, t1) in theta.tolist():
        det = a * d - b * c
        ia, ib, ic, id_ = d / det, -b / det, -c / det, a / det
        rows.append([[ia, ib, -(ia * t0 + ib * t1)], [ic, id_, -(ic * t0 + id_ * t1)]])
    return torch.tensor(rows, dtype=torch.float64).reshape(-1, 2, 3)


def stnbhwd_to_torch(T: ArrayLike, size: int) -> np.ndarray:
    """Convert the authors' stnbhwd 2x3 matrix (align_corners=True, (row, col, 1) ordering) to a PyTorch
    ``affine_grid`` matrix for ``align_corners=False`` on a ``size`` x ``size`` map. T: (..., 2, 3).

    Step 1 swaps both the rows and the first two columns ((row, col) -> (x, y)). Step 2 rescales between the
    align_corners=True normalisation (pixel centres at +-1) and False (map edges at +-1): n_true = k * n_false with
    k = size / (size - 1), so theta_false = [[A, t/k]] with the same A.
    """
    T = np.asarray(T, dtype=np.float64)
    out = np.empty_like(T)
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = T[..., 1, 1], T[..., 1, 0], T[..., 1, 2]
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = T[..., 0, 1], T[..., 0, 0], T[..., 0, 2]
    k = size / (size - 1.0)
    out[..., :, 2] /= k
    return out


def delta_from_warp_matrix(theta: ArrayLike, extent: float) -> np.ndarray:
    """Inverse of ``warp_matrix``: (..., 2, 3) -> (dx, dy, dtheta) (..., 3) (rotation part assumed orthonormal)."""
    th = np.asarray(theta, dtype=np.float64)
    h = extent / 2.0
    dtheta = np.arctan2(th[..., 0, 1], th[..., 0, 0])
    return np.stack([-th[..., 1, 2] * h, -th[..., 0, 2] * h, dtheta], axis=-1)


# ----------------------------------------------------------------------------------------------------------------
# Map presets
# ----------------------------------------------------------------------------------------------------------------
#: Local map geometry presets: (size in cells, extent in metres).
LOCAL_MAP_PRESETS: dict[str, tuple[int, float]] = {
    "paper": (32, 7.68),     # Sec. III-F: 32 x 32 covering 7.68 m x 7.68 m (0.24 m cells)
    "authors": (32, 15.36),  # the released code: 256 px x 0.06 m, downscaled to 32 (0.48 m cells)
}


def local_map_preset(name: str) -> tuple[int, float]:
    """(size, extent_m) of a named local-map preset; ValueError naming the key for an unknown one."""
    try:
        return LOCAL_MAP_PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown local map preset {name!r}; choose one of {sorted(LOCAL_MAP_PRESETS)}") from None
