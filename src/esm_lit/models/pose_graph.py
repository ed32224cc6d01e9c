"""An SE(2) pose graph over the HDU's trajectory, closed by registered loop closures (``corrector: posegraph``).

Our variant of the GU's map correction, beside the paper's learned 3D-CNN: instead of learning to repair the
global map, repair the *trajectory* and redraw the map from it (the memory is rebuilt by replaying the BVU's
observations at the corrected poses, ``ESMNCore``).

Unknowns are keyframe poses X_k, k = 0..K-1, the pose of step k * ``every`` (world frame, metres / radians; X_0 is
held at its start value). Step s sits at X_{k(s)} ∘ O_s with O_s the measured egomotion composed from keyframe
k(s) to s (fixed). Edges, residual ``r = [Rot(-z_theta) (p_xy - z_xy), wrap(p_theta - z_theta)]`` of the predicted
relative pose p against the measured one z:
* odometry, keyframe k -> k + 1: z = the composed measured egomotion, covariance propagated step by step from the
  per-step noise ``std_i = noise * |delta_i| + floor_i`` (the HDU's model, sim/noise.py);
* loop closure, step a -> step t: z = the registered relative pose (ViewRegistration), std ``loop_std``
  (metres, metres, radians), with a Cauchy robust weight; after convergence, loop edges whose chi-square exceeds
  ``gate`` are switched off and the graph is solved again, so a wrong registration does not bend the trajectory.

Solved by Gauss-Newton on the dense normal equations (3K unknowns; ~200 keyframes for a 1,600-step episode at
every = 8; cost: docs/notes/2026-12-cost-measurements.md). Jacobians are finite differences of ``geometry.compose`` /
``geometry.relative`` (the one convention module), vectorised over edges.
"""
from __future__ import annotations

import math

import numpy as np
import torch

from esm_lit import geometry as G


def _residual(xa: np.ndarray, oa: np.ndarray, xb: np.ndarray, ob: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(E,3) residuals of edges from X_a ∘ O_a to X_b ∘ O_b against measured relative poses z (E,3)."""
    p = G.relative(G.compose(xa, oa), G.compose(xb, ob))
    e = G.relative(z, p)
    return np.stack([e[:, 0], e[:, 1], G.wrap_angle(e[:, 2])], 1)


class PoseGraph:
    """Online pose graph of one episode (see the module docstring).

    every: steps per keyframe; noise, floor_m, floor_deg: the per-step odometry noise model; loop_std (3,): std of
    a registered loop closure (m, m, rad); cauchy: scale of the robust weight (in std units); gate: chi-square
    (3 dof) above which a loop edge is dropped; iterations: Gauss-Newton iterations per solve. register_every,
    solve_every: the schedule ESMNCore keeps (at most one registration / one solve per that many steps).
    """

    def __init__(self, every: int = 32, noise: float = 0.15, floor_m: float = 0.005, floor_deg: float = 0.2,
                 loop_std=(0.2, 0.2, math.radians(4.0)), cauchy: float = 2.0, gate: float = 16.27,
                 iterations: int = 6, register_every: int = 2, solve_every: int = 2):
        if every < 1:
            raise ValueError(f"every={every} must be >= 1 step")
        if noise < 0 or floor_m <= 0 or floor_deg <= 0:
            raise ValueError(f"noise={noise} must be >= 0, floor_m={floor_m} and floor_deg={floor_deg} > 0")
        loop_std = np.asarray(loop_std, np.float64).reshape(3)
        if not (loop_std > 0).all() or cauchy <= 0 or gate <= 0 or iterations < 1:
            raise ValueError("loop_std, cauchy, gate must be > 0 and iterations >= 1")
        if register_every < 1 or solve_every < 1:
            raise ValueError(f"register_every={register_every} and solve_every={solve_every} must be >= 1 step")
        self.register_every, self.solve_every = int(register_every), int(solve_every)
        self.every, self.noise = int(every), float(noise)
        self.floor = np.array([floor_m, floor_m, math.radians(floor_deg)])
        self.loop_info = 1.0 / loop_std ** 2
        self.cauchy, self.gate, self.iterations = float(cauchy), float(gate), int(iterations)
        self.reset(np.zeros(3))

    def reset(self, start_pose) -> None:
        """A new episode whose step 0 is at ``start_pose`` (3,) (after step 0's own egomotion)."""
        self.keys = [np.asarray(start_pose, np.float64).reshape(3).copy()]   # X_k
        self.dead_reckoning = [self.keys[0].copy()]                           # X_k from the odometry alone
        self.offsets = [np.zeros(3)]                                          # O_s
        self.cov = np.zeros((3, 3))                                           # of O_s, the current step
        self.odo: list[tuple[np.ndarray, np.ndarray]] = []                    # (z, info) keyframe k -> k + 1
        self.loops: list[tuple[int, int, np.ndarray]] = []                    # (a, t, z)
        self.active = np.zeros(0, bool)                                       # loop edges in use

    def __len__(self) -> int:
        return len(self.offsets)

    def add_step(self, delta) -> None:
        """Append step s = len(self) with measured egomotion ``delta`` (3,) from step s - 1."""
        d = np.asarray(delta, np.float64).reshape(3)
        s = len(self.offsets)
        std = self.noise * np.abs(d) + self.floor
        prev = self.offsets[-1]
        if s % self.every == 0:  # a new keyframe: close the odometry edge of the last one
            z = G.compose(prev, d)
            cov = self._propagate(prev, d, self.cov, std)
            self.odo.append((z, np.linalg.inv(cov + 1e-12 * np.eye(3))))
            self.keys.append(G.compose(self.keys[-1], z))
            self.dead_reckoning.append(G.compose(self.dead_reckoning[-1], z))
            self.offsets.append(np.zeros(3))
            self.cov = np.zeros((3, 3))
        else:
            self.cov = self._propagate(prev, d, self.cov, std)
            self.offsets.append(G.compose(prev, d))

    @staticmethod
    def _propagate(o: np.ndarray, d: np.ndarray, cov: np.ndarray, std: np.ndarray) -> np.ndarray:
        """Covariance of o ∘ d from cov(o) and independent per-component std of d (finite-difference Jacobians)."""
        h = 1e-6
        eye = np.eye(3) * h
        jo = (G.compose(o[None] + eye, d[None]) - G.compose(o[None] - eye, d[None])).T / (2 * h)
        jd = (G.compose(o[None], d[None] + eye) - G.compose(o[None], d[None] - eye)).T / (2 * h)
        return jo @ cov @ jo.T + jd @ np.diag(std ** 2) @ jd.T

    def add_loop(self, a: int, t: int, rel) -> None:
        """A loop closure: step ``t``'s pose in the frame of step ``a`` is ``rel`` (3,) (a < t < len(self))."""
        if not 0 <= a < t < len(self.offsets):
            raise ValueError(f"loop edge {a} -> {t} must satisfy 0 <= a < t < {len(self.offsets)} steps")
        self.loops.append((int(a), int(t), np.asarray(rel, np.float64).reshape(3).copy()))
        self.active = np.append(self.active, True)

    def pose(self, s: int) -> np.ndarray:
        """(3,) the current estimate of step s."""
        return G.compose(self.keys[s // self.every], self.offsets[s])

    def odometry_pose(self, s: int) -> np.ndarray:
        """(3,) step s by dead reckoning alone (the loop edges ignored)."""
        return G.compose(self.dead_reckoning[s // self.every], self.offsets[s])

    def poses(self) -> np.ndarray:
        """(S,3) the current estimates of every step."""
        k = np.arange(len(self.offsets)) // self.every
        return G.compose(np.asarray(self.keys)[k], np.asarray(self.offsets))

    # -- solving --------------------------------------------------------------------------------------------
    def _edges(self):
        """(ia, oa, ib, ob, z, info (E,3,3), is_loop (E,)) of the odometry edges and the active loop edges."""
        n = len(self.odo)
        ia, ib = list(range(n)), list(range(1, n + 1))
        oa, ob = [np.zeros(3)] * n, [np.zeros(3)] * n
        z = [e[0] for e in self.odo]
        info = [e[1] for e in self.odo]
        loops = [e for e, on in zip(self.loops, self.active) if on]
        for a, t, r in loops:
            ia.append(a // self.every), ib.append(t // self.every)
            oa.append(self.offsets[a]), ob.append(self.offsets[t])
            z.append(r), info.append(np.diag(self.loop_info))
        is_loop = np.r_[np.zeros(n, bool), np.ones(len(loops), bool)]
        return (np.asarray(ia, int), np.asarray(oa).reshape(-1, 3), np.asarray(ib, int), np.asarray(ob).reshape(-1, 3),
                np.asarray(z).reshape(-1, 3), np.asarray(info).reshape(-1, 3, 3), is_loop)

    def _chi2(self, X, edges) -> np.ndarray:
        ia, oa, ib, ob, z, info, _ = edges
        r = _residual(X[ia], oa, X[ib], ob, z)
        return np.einsum("ei,eij,ej->e", r, info, r)

    def _gauss_newton(self, X: np.ndarray, edges) -> np.ndarray:
        ia, oa, ib, ob, z, info, is_loop = edges
        K, h = len(X), 1e-6
        if K < 2:
            return X
        for _ in range(self.iterations):
            r = _residual(X[ia], oa, X[ib], ob, z)
            chi = np.einsum("ei,eij,ej->e", r, info, r)
            w = np.where(is_loop, 1.0 / (1.0 + chi / self.cauchy ** 2), 1.0)
            W = info * w[:, None, None]
            J = np.empty((len(z), 3, 6))  # d r / d (X_a, X_b), central differences
            for j in range(6):
                e = np.zeros(3)
                e[j % 3] = h
                xa, xb = (X[ia] + e, X[ib]) if j < 3 else (X[ia], X[ib] + e)
                xa2, xb2 = (X[ia] - e, X[ib]) if j < 3 else (X[ia], X[ib] - e)
                J[:, :, j] = (_residual(xa, oa, xb, ob, z) - _residual(xa2, oa, xb2, ob, z)) / (2 * h)
            idx = np.concatenate([3 * ia[:, None] + np.arange(3), 3 * ib[:, None] + np.arange(3)], 1)  # (E,6)
            H = np.zeros((3 * K, 3 * K))
            g = np.zeros(3 * K)
            np.add.at(H, (idx[:, :, None], idx[:, None, :]), np.einsum("eji,ejk,ekl->eil", J, W, J))
            np.add.at(g, idx, np.einsum("eji,ejk,ek->ei", J, W, r))
            # X_0 held: solve for the others (H is symmetric positive definite once X_0 is fixed)
            Hf = torch.from_numpy(H[3:, 3:] + 1e-9 * np.eye(3 * K - 3))
            dx = -torch.cholesky_solve(torch.from_numpy(g[3:])[:, None], torch.linalg.cholesky(Hf))[:, 0].numpy()
            X = X.copy()
            X[1:] += dx.reshape(K - 1, 3)
            X[:, 2] = G.wrap_angle(X[:, 2])
            if np.abs(dx).max() < 1e-4:
                break
        return X

    def optimize(self) -> int:
        """Solve the graph with every loop edge from the dead-reckoned trajectory, then switch off the loop edges
        whose chi-square exceeds ``gate`` and solve again. Each call decides afresh from all the edges (an early
        decision taken on few edges is not kept), and starting from the odometry keeps a wrong estimate from
        steering the solution. Returns the number of loop edges in use."""
        if not self.loops:
            return 0
        self.active[:] = True
        edges = self._edges()
        X = self._gauss_newton(np.asarray(self.dead_reckoning), edges)
        bad = self._chi2(X, edges)[edges[6]] > self.gate
        if bad.any():
            self.active[bad] = False
            X = self._gauss_newton(np.asarray(self.dead_reckoning), self._edges())
        self.keys = [x for x in X]
        return int(self.active.sum())


__all__ = ["PoseGraph"]
