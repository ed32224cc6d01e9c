"""Egomotion measurement noise (the HDU's motion sensor), 15 % as in the paper's Table I by default.

Model (per step t >= 1, independently per component, seeded):
``measured_i = true_i + N(0, (sigma * |true_i|)^2 + floor_i^2)`` for i in (dx, dy, dtheta), i.e. multiplicative
Gaussian noise with standard deviation ``sigma`` (0.15) times the component's magnitude, plus optional additive
floors ``floor_m`` (dx, dy, metres) and ``floor_deg`` (dtheta, degrees) so that standing still or driving straight
also drifts. Row 0 (no motion) stays 0. ``pose_measured`` integrates the measured egomotion from the true first pose
(geometry.integrate), so it drifts from ``pose`` as the episode goes on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from esm_lit import geometry as geo


@dataclass(frozen=True)
class NoiseSpec:
    """sigma: relative std (0.15 = 15 %); floor_m: additive std of dx, dy (m); floor_deg: additive std of dtheta."""

    sigma: float = 0.15
    floor_m: float = 0.0
    floor_deg: float = 0.0

    def __post_init__(self) -> None:
        for name in ("sigma", "floor_m", "floor_deg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"noise.{name} must be a finite number >= 0, got {v}")


def measure_egomotion(delta: np.ndarray, rng: np.random.Generator, spec: NoiseSpec | None = None) -> np.ndarray:
    """Noisy measurement of true egomotion ``delta`` (T, 3) (dx, dy, dtheta; row 0 = 0). Returns (T, 3) float64."""
    spec = spec or NoiseSpec()
    delta = np.asarray(delta, dtype=np.float64).reshape(-1, 3)
    floor = np.array([spec.floor_m, spec.floor_m, math.radians(spec.floor_deg)])
    std = np.sqrt((spec.sigma * np.abs(delta)) ** 2 + floor ** 2)
    out = delta + rng.standard_normal(delta.shape) * std
    out[0] = 0.0
    out[:, 2] = geo.wrap_angle(out[:, 2])
    return out


def measured_poses(delta_measured: np.ndarray, start_pose: np.ndarray) -> np.ndarray:
    """Dead-reckoned poses (T, 3) from measured egomotion (T, 3) (row 0 = 0) and the true first pose (3,)."""
    return geo.integrate(delta_measured, start=start_pose)
