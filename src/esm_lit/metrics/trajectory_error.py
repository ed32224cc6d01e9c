"""Trajectory error in the SLAM community's terms, as evo (``evo_ape`` / ``evo_rpe``) computes it, on SE(2) poses.

Poses are (N, 3) ``(x, y, theta)`` world-frame metres / radians (``geometry``'s convention; every composition goes
through ``geometry.compose`` / ``geometry.relative``); ``est[i]`` and ``ref[i]`` are the same instant.

* **ATE** (absolute trajectory error, ``evo_ape tum ref est --align``): the RMSE of the position differences after
  the rigid alignment of ``est`` onto ``ref`` (Umeyama / Horn without scale: the rotation and translation that
  minimise the summed squared position differences), metres. The alignment here is a proper rotation (SE(2));
  evo aligns the lifted SE(3) positions, which for planar points also admits an in-plane mirror, so the two agree
  whenever the mirror does not fit better (any estimate that resembles its reference).
* **RPE per metre** (``evo_rpe tum ref est --delta 1 --delta_unit m``): consecutive pose pairs (i, j) such that
  the path travelled on ``est`` from i reaches ``delta_m`` metres at j (evo's accumulation, reset at each pair);
  per pair the error pose ``E = (ref_i^-1 ref_j)^-1 (est_i^-1 est_j)``: its translation norm (metres) and its
  rotation angle (degrees). Reported as the RMSE over the pairs (NaN when the path is shorter than ``delta_m``).
  RPE does not depend on a rigid alignment.
"""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor

from esm_lit.geometry import compose, relative, wrap_angle
from esm_lit.metrics._aggregate import PerMapMetric


def _check_pair(est, ref) -> tuple[np.ndarray, np.ndarray]:
    est = np.asarray(est, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if est.ndim != 2 or est.shape[1] != 3 or ref.shape != est.shape:
        raise ValueError(f"est and ref must both have shape (N, 3) (x, y, theta); got {est.shape} and {ref.shape}")
    if est.shape[0] == 0:
        raise ValueError("empty input: est has no pose")
    if not (np.isfinite(est).all() and np.isfinite(ref).all()):
        raise ValueError("est or ref contains NaN or Inf")
    return est, ref


def align_se2(est, ref) -> np.ndarray:
    """The rigid transform (3,) ``(tx, ty, phi)`` with ``compose(g, est)`` closest to ``ref`` in positions (least
    squares, no scale; Horn's closed form in 2-D). est, ref: (N, 3). A single pose: its translation only.

    >>> g = align_se2([[0, 0, 0], [1, 0, 0]], [[1, 1, 0], [1, 2, 0]])
    >>> np.round(g, 6).tolist()  # rotate by +90 deg, then shift to (1, 1)
    [1.0, 1.0, 1.570796]
    """
    est, ref = _check_pair(est, ref)
    mx, my = est[:, :2].mean(0), ref[:, :2].mean(0)
    x, y = est[:, :2] - mx, ref[:, :2] - my
    c = y.T @ x  # (2, 2) cross-covariance: sum_i y_i x_i^T
    phi = math.atan2(c[1, 0] - c[0, 1], c[0, 0] + c[1, 1])
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    t = my - rot @ mx
    return np.array([t[0], t[1], phi])


def ape_errors(est, ref, align: bool = True) -> np.ndarray:
    """(N,) position error (metres) of each pose of ``est`` against ``ref`` (N, 3), after ``align_se2`` when
    ``align`` (evo's APE w.r.t. the translation part)."""
    est, ref = _check_pair(est, ref)
    if align:
        est = compose(align_se2(est, ref), est)
    return np.hypot(est[:, 0] - ref[:, 0], est[:, 1] - ref[:, 1])


def absolute_trajectory_error(est, ref, align: bool = True) -> float:
    """ATE: RMSE of ``ape_errors`` (metres). est, ref: (N, 3).

    >>> ref = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    >>> round(absolute_trajectory_error(compose([5.0, -2.0, 0.7], ref), ref), 9)  # a rigid copy: 0 aligned
    0.0
    >>> round(absolute_trajectory_error(ref + [0.3, 0.4, 0.0], ref, align=False), 9)  # a constant 0.5 m offset
    0.5
    """
    e = ape_errors(est, ref, align)
    return float(np.sqrt(np.mean(e * e)))


def path_pairs(poses, delta_m: float = 1.0) -> list[tuple[int, int]]:
    """evo's consecutive pairs by travelled distance: (i, j) where the path on ``poses`` (N, 3) from i first
    reaches ``delta_m`` metres at j; the next pair starts at j.

    >>> path_pairs([[0.0, 0, 0], [0.6, 0, 0], [1.2, 0, 0], [1.5, 0, 0], [2.5, 0, 0]], 1.0)
    [(0, 2), (2, 4)]
    """
    if not delta_m > 0:
        raise ValueError(f"delta_m={delta_m} must be > 0 metres")
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    steps = np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1])).tolist()
    ids, path = [0], 0.0
    for i, d in enumerate(steps, start=1):  # evo sums step by step and resets at each pair: same rounding
        path += d
        if path >= delta_m:
            ids.append(i)
            path = 0.0
    return list(zip(ids, ids[1:]))


def rpe_errors(est, ref, delta_m: float = 1.0, pairs_from_reference: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Per pair (P,) translation error (metres) and (P,) rotation error (degrees) of the relative poses over
    ``delta_m`` metres of path (on ``est``, or on ``ref`` with ``pairs_from_reference``). est, ref: (N, 3)."""
    est, ref = _check_pair(est, ref)
    pairs = np.asarray(path_pairs(ref if pairs_from_reference else est, delta_m), dtype=np.int64).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    e = relative(relative(ref[i], ref[j]), relative(est[i], est[j]))
    return np.hypot(e[:, 0], e[:, 1]), np.degrees(np.abs(wrap_angle(e[:, 2])))


def relative_pose_error(est, ref, delta_m: float = 1.0, pairs_from_reference: bool = False) -> tuple[float, float]:
    """RPE per ``delta_m`` metres: (RMSE of the translation errors in metres, RMSE of the rotation errors in
    degrees) over the pairs of ``rpe_errors``; (NaN, NaN) when no pair exists.

    >>> ref = np.array([[0.5 * k, 0.0, 0.0] for k in range(5)])
    >>> est = ref.copy(); est[:, 0] *= 1.1  # 10 % too long: 0.1 m error per metre travelled
    >>> [round(v, 6) for v in relative_pose_error(est, ref, 1.0)]
    [0.1, 0.0]
    """
    t, r = rpe_errors(est, ref, delta_m, pairs_from_reference)
    if t.size == 0:
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(t * t))), float(np.sqrt(np.mean(r * r)))


class TrajectoryError(PerMapMetric):
    """ATE and RPE per ``delta_m`` metres over routes: mean and ddof=1 std of the per-route values.

    ``update(est, ref)``: one route, (N, 3) arrays or tensors each. ``compute()``: {"ate", "ate_std", "rpe",
    "rpe_std", "rpe_deg", "rpe_deg_std", their ``*_nan_count`` (routes shorter than ``delta_m``), "count"}, 0-dim
    float64 (metres, metres per ``delta_m``, degrees per ``delta_m``).

    >>> m = TrajectoryError()
    >>> ref = np.array([[0.5 * k, 0.0, 0.0] for k in range(5)])
    >>> m.update(ref + [0.0, 0.2, 0.0], ref)
    >>> out = m.compute(); round(float(out["ate"]), 6), round(float(out["rpe"]), 6), int(out["count"])
    (0.0, 0.0, 1)
    """

    higher_is_better = False

    def __init__(self, delta_m: float = 1.0, align: bool = True, **kwargs) -> None:
        super().__init__(keys=("ate", "rpe", "rpe_deg"), **kwargs)
        if not delta_m > 0:
            raise ValueError(f"delta_m={delta_m} must be > 0 metres")
        self.delta_m, self.align = float(delta_m), bool(align)

    def update(self, est, ref) -> None:
        est = est.detach().cpu().double().numpy() if isinstance(est, Tensor) else est
        ref = ref.detach().cpu().double().numpy() if isinstance(ref, Tensor) else ref
        ate = absolute_trajectory_error(est, ref, self.align)
        rpe, rpe_deg = relative_pose_error(est, ref, self.delta_m)
        self._accumulate({k: torch.tensor([v], dtype=torch.float64)
                          for k, v in (("ate", ate), ("rpe", rpe), ("rpe_deg", rpe_deg))})


__all__ = ["TrajectoryError", "absolute_trajectory_error", "align_se2", "ape_errors", "path_pairs",
           "relative_pose_error", "rpe_errors"]
