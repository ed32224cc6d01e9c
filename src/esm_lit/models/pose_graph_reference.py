"""The hand-written pose-graph solver (``PoseGraph(backend="reference")``), kept as the test oracle of the GTSAM
back end (models/pose_graph_gtsam.py): an independent implementation of the same cost (its own residual, Jacobians
and robust weighting), so the tests can check that the GTSAM graph is the graph we mean.

Gauss-Newton on the dense normal equations over the keyframe poses (3K unknowns, X_0 held), iteratively reweighted
with the Cauchy weight on the loop edges; Jacobians are central finite differences of ``geometry.compose`` /
``geometry.relative`` (the one convention module), vectorised over edges. Residual of an edge from step a to step b
with measured relative pose z: ``r = Log(z^-1 ∘ p)`` (m, m, rad), the SE(2) logarithm (GTSAM's Pose2 chart, so both
back ends minimise the same cost; to first order the (x, y, theta) of ``relative(z, p)``) of the predicted relative
pose ``p = relative(X_ka ∘ O_a, X_kb ∘ O_b)``.
"""
from __future__ import annotations

import numpy as np
import torch

from esm_lit import geometry as G


def log_se2(e: np.ndarray) -> np.ndarray:
    """(E,3) SE(2) logarithm (tangent vx, vy in m, omega in rad) of relative poses e (E,3) (x, y, theta)."""
    w = G.wrap_angle(e[:, 2])
    half = 0.5 * w
    small = np.abs(w) < 1e-6
    a = np.where(small, 1.0 - w ** 2 / 12.0, half / np.tan(np.where(small, 1.0, half)))  # (w/2) cot(w/2)
    return np.stack([a * e[:, 0] + half * e[:, 1], -half * e[:, 0] + a * e[:, 1], w], 1)


def residual(xa: np.ndarray, oa: np.ndarray, xb: np.ndarray, ob: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(E,3) residuals ``Log(z^-1 ∘ p)`` (m, m, rad) of edges from X_a ∘ O_a to X_b ∘ O_b against measured relative
    poses z (E,3)."""
    p = G.relative(G.compose(xa, oa), G.compose(xb, ob))
    return log_se2(G.relative(z, p))


class ReferenceSolver:
    """Batch Gauss-Newton from the dead-reckoned keyframes at every solve (``batch`` only decides whether the
    loop edges ``PoseGraph.retire_after`` retired are tried: an online solve leaves them off, as GTSAM's does)."""

    def __init__(self, graph):
        self.graph = graph

    def reset(self) -> None:
        """A new episode (no state kept between solves)."""

    def solve(self, batch: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(keys (K,3), active (L,) bool): all loop edges on (online: all but the retired ones), solve, switch off
        those whose chi-square exceeds ``gate``, solve again (both from the odometry)."""
        g = self.graph
        active = np.ones(len(g.loops), bool) if batch else ~g.retired
        dead = np.asarray(g.dead_reckoning)
        edges = g.edges(active)
        X = self._gauss_newton(dead, edges)
        bad = self.chi2(X, edges)[edges[6]] > g.gate  # over the edges in use, in order
        if bad.any():
            active[np.flatnonzero(active)[bad]] = False
            X = self._gauss_newton(dead, g.edges(active))
        return X, active

    @staticmethod
    def chi2(X: np.ndarray, edges) -> np.ndarray:
        """(E,) squared Mahalanobis norm of every edge's residual at keyframes X (K,3)."""
        ia, oa, ib, ob, z, info, _ = edges
        r = residual(X[ia], oa, X[ib], ob, z)
        return np.einsum("ei,eij,ej->e", r, info, r)

    def _gauss_newton(self, X: np.ndarray, edges) -> np.ndarray:
        ia, oa, ib, ob, z, info, is_loop = edges
        g = self.graph
        K, h = len(X), 1e-6
        if K < 2:
            return X
        for _ in range(g.iterations):
            r = residual(X[ia], oa, X[ib], ob, z)
            chi = np.einsum("ei,eij,ej->e", r, info, r)
            w = np.where(is_loop, 1.0 / (1.0 + chi / g.cauchy ** 2), 1.0)
            W = info * w[:, None, None]
            J = np.empty((len(z), 3, 6))  # d r / d (X_a, X_b), central differences
            for j in range(6):
                e = np.zeros(3)
                e[j % 3] = h
                xa, xb = (X[ia] + e, X[ib]) if j < 3 else (X[ia], X[ib] + e)
                xa2, xb2 = (X[ia] - e, X[ib]) if j < 3 else (X[ia], X[ib] - e)
                J[:, :, j] = (residual(xa, oa, xb, ob, z) - residual(xa2, oa, xb2, ob, z)) / (2 * h)
            idx = np.concatenate([3 * ia[:, None] + np.arange(3), 3 * ib[:, None] + np.arange(3)], 1)  # (E,6)
            H = np.zeros((3 * K, 3 * K))
            grad = np.zeros(3 * K)
            np.add.at(H, (idx[:, :, None], idx[:, None, :]), np.einsum("eji,ejk,ekl->eil", J, W, J))
            np.add.at(grad, idx, np.einsum("eji,ejk,ek->ei", J, W, r))
            # X_0 held: solve for the others (H is symmetric positive definite once X_0 is fixed)
            Hf = torch.from_numpy(H[3:, 3:] + 1e-9 * np.eye(3 * K - 3))
            dx = -torch.cholesky_solve(torch.from_numpy(grad[3:])[:, None], torch.linalg.cholesky(Hf))[:, 0].numpy()
            X = X.copy()
            X[1:] += dx.reshape(K - 1, 3)
            X[:, 2] = G.wrap_angle(X[:, 2])
            if np.abs(dx).max() < g.tolerance:
                break
        return X


__all__ = ["ReferenceSolver", "log_se2", "residual"]
