"""The GTSAM back end of the pose graph (``PoseGraph(backend="gtsam")``, the default; models/pose_graph.py).

Variables: the keyframe poses X_k as ``gtsam.Pose2`` (key k), whose (x, y, theta) is geometry's pose (world frame,
metres, radians: tests/models/test_pose_graph_gtsam.py checks compose / between against ``esm_lit.geometry``).
Factors: a tight ``PriorFactorPose2`` holds X_0; odometry ``BetweenFactorPose2(k, k + 1)`` with the propagated
covariance; a loop edge from step a to step t (measured z, covariance ``diag(loop_std^2)``) between their
keyframes with the offsets folded in, ``z' = O_a ∘ z ∘ O_t^-1`` and covariance ``Ad(O_t) Σ Ad(O_t)^T``, which is
the same whitened residual as ``Log(z^-1 ∘ relative(X_ka ∘ O_a, X_kt ∘ O_t))`` (conjugation), wrapped in
``noiseModel.Robust`` with ``mEstimator.Cauchy(cauchy)``. A loop edge within one keyframe moves nothing: it gets no
factor, only its (constant) chi-square for the gate.

Online (``solve(batch=False)``): one iSAM2 kept over the episode; an update adds the keyframes and loop edges since
the last solve (and the edges the last gate switched off, so each solve decides afresh), further updates until no
keyframe moves by ``tolerance``; then the gated edges are removed from it and it converges again. With
``PoseGraph.retire_after`` an edge gated that many solves in a row is left out (not put back). A removed edge's
factor slot is reused (``findUnusedFactorSlots``); the edges are kept stacked for the vectorised gate, grown as
they come (a solve's own work is the new edges, the iSAM2 update and one estimate of the K keyframes). Batch
(``solve(batch=True)``, ``PoseGraph.smooth()``): Levenberg-Marquardt on the whole graph from the dead-reckoned
keyframes to convergence (relative decrease of the error below 1e-12, at most 100 iterations), gated and solved
again, as the reference solver does.
"""
from __future__ import annotations

import gtsam
import numpy as np

from esm_lit import geometry as G
from esm_lit.models.pose_graph_reference import log_se2

_PRIOR_SIGMA = 1e-6  # m, m, rad: X_0 held (a prior, not a constraint, so iSAM2's Cholesky applies)
_LM_MAX_ITERATIONS = 100


def to_pose2(p) -> gtsam.Pose2:
    """geometry's pose (x, y, theta) (3,) -> ``gtsam.Pose2``."""
    p = np.asarray(p, np.float64).reshape(3)
    return gtsam.Pose2(float(p[0]), float(p[1]), float(p[2]))


def from_values(values: gtsam.Values, n: int) -> np.ndarray:
    """(n,3) poses (x, y, theta) of keys 0..n-1 of ``values`` (which holds exactly those, as Pose2)."""
    out = gtsam.utilities.extractPose2(values).reshape(-1, 3)
    if len(out) != n:
        raise ValueError(f"expected {n} keyframe poses, the GTSAM values hold {len(out)}")
    return out


class _Loop:
    """One loop edge as GTSAM sees it: keyframes (ka, kb), the folded measurement ``z`` (3,) and its information
    (3,3), and its robust factor (None within one keyframe)."""

    def __init__(self, graph, a: int, t: int, z: np.ndarray):
        every = graph.every
        self.ka, self.kb = a // every, t // every
        self.z = G.compose(G.compose(graph.offsets[a], z), G.invert(graph.offsets[t]))
        ad = to_pose2(graph.offsets[t]).AdjointMap()
        cov = ad @ np.diag(graph.loop_std ** 2) @ ad.T
        self.info = np.linalg.inv(cov)
        robust = gtsam.noiseModel.Robust.Create(gtsam.noiseModel.mEstimator.Cauchy.Create(graph.cauchy),
                                                gtsam.noiseModel.Gaussian.Covariance(cov))
        self.factor = None if self.ka == self.kb else gtsam.BetweenFactorPose2(self.ka, self.kb, to_pose2(self.z),
                                                                               robust)


class GtsamSolver:
    """Solves ``graph`` (a PoseGraph) with GTSAM (module docstring)."""

    def __init__(self, graph):
        self.graph = graph
        self.reset()

    def reset(self) -> None:
        """A new episode: an empty iSAM2."""
        params = gtsam.ISAM2Params()
        params.setRelinearizeThreshold(self.graph.relinearize_threshold)
        params.relinearizeSkip = 1
        params.enablePartialRelinearizationCheck = self.graph.partial_relinearization
        params.findUnusedFactorSlots = True  # a removed edge's slot is reused: the factor list stays the graph's size
        self.isam = gtsam.ISAM2(params)
        self.n_keys = 0            # keyframes in the iSAM2
        self.edges: list[_Loop] = []
        self.slot = np.zeros(0, int)       # each loop edge's factor index in the iSAM2 (-1: not in it)
        self.has_factor = np.zeros(0, bool)  # False: within one keyframe (no factor)
        self._ka, self._kb = np.zeros(64, int), np.zeros(64, int)  # stacked edges, grown as edges come
        self._z, self._info = np.zeros((64, 3)), np.zeros((64, 3, 3))
        self.last_touched = 0      # variables iSAM2 re-eliminated in the last online solve (all its updates)

    # -- building -----------------------------------------------------------------------------------------
    def _odometry(self, k: int) -> gtsam.BetweenFactorPose2:
        z, info = self.graph.odo[k]
        return gtsam.BetweenFactorPose2(k, k + 1, to_pose2(z), gtsam.noiseModel.Gaussian.Information(info))

    @staticmethod
    def _prior(x0: np.ndarray) -> gtsam.PriorFactorPose2:
        return gtsam.PriorFactorPose2(0, to_pose2(x0), gtsam.noiseModel.Isotropic.Sigma(3, _PRIOR_SIGMA))

    def _sync_edges(self) -> None:
        """Take the loop edges added to the graph since the last solve (O(new edges))."""
        g, n = self.graph, len(self.edges)
        new = [_Loop(g, a, t, z) for a, t, z in g.loops[n:]]
        if not new:
            return
        m = n + len(new)
        if m > len(self._ka):
            grow = max(m, 2 * len(self._ka))
            self._ka, self._kb = np.resize(self._ka, grow), np.resize(self._kb, grow)
            self._z, self._info = np.resize(self._z, (grow, 3)), np.resize(self._info, (grow, 3, 3))
        for i, e in enumerate(new, n):
            self._ka[i], self._kb[i], self._z[i], self._info[i] = e.ka, e.kb, e.z, e.info
        self.edges.extend(new)
        self.slot = np.r_[self.slot, np.full(len(new), -1)]
        self.has_factor = np.r_[self.has_factor, [e.factor is not None for e in new]]

    def chi2(self, keys: np.ndarray) -> np.ndarray:
        """(L,) squared Mahalanobis norm of every loop edge's residual ``Log(z^-1 ∘ X_ka^-1 ∘ X_kb)`` at keyframes
        ``keys`` (K,3) (what the factor whitens, vectorised)."""
        n = len(self.edges)
        ka, kb, z, info = self._ka[:n], self._kb[:n], self._z[:n], self._info[:n]
        r = log_se2(G.relative(z, G.relative(keys[ka], keys[kb])))
        return np.einsum("ei,eij,ej->e", r, info, r)

    def _gate(self, keys: np.ndarray) -> np.ndarray:
        """(L,) bool: the loop edges whose chi-square at ``keys`` is within the gate."""
        return self.chi2(keys) <= self.graph.gate

    # -- solving ------------------------------------------------------------------------------------------
    def solve(self, batch: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(keys (K,3), active (L,) bool): all loop edges on, solve, switch off those whose chi-square exceeds
        ``gate``, solve again (``batch``: Levenberg-Marquardt from the odometry; otherwise iSAM2, incremental)."""
        self._sync_edges()
        if batch:
            return self._batch()
        self.last_touched = 0
        tried = ~self.graph.retired  # (L,) all edges unless ``retire_after`` retired some (PoseGraph)
        keys = self._isam(tried)
        active = self._gate(keys) & tried
        if (active != tried).any():
            keys = self._isam(active)
        return keys, active

    def _batch(self) -> tuple[np.ndarray, np.ndarray]:
        g = self.graph
        dead = np.asarray(g.dead_reckoning)
        initial = gtsam.Values()
        for k, x in enumerate(dead):
            initial.insert(k, to_pose2(x))
        params = gtsam.LevenbergMarquardtParams()  # to convergence: the final solve, not a per-step budget
        params.setMaxIterations(_LM_MAX_ITERATIONS)
        params.setRelativeErrorTol(1e-12)
        params.setAbsoluteErrorTol(1e-15)

        def lm(active: np.ndarray) -> np.ndarray:
            graph = gtsam.NonlinearFactorGraph()
            graph.add(self._prior(dead[0]))
            for k in range(len(g.odo)):
                graph.add(self._odometry(k))
            for i in np.flatnonzero(active & self.has_factor):
                graph.add(self.edges[i].factor)
            return from_values(gtsam.LevenbergMarquardtOptimizer(graph, initial, params).optimize(), len(dead))

        active = np.ones(len(self.edges), bool)
        keys = lm(active)
        active = self._gate(keys)
        if not active.all():
            keys = lm(active)
        return keys, active

    def _isam(self, active: np.ndarray) -> np.ndarray:
        """Bring the iSAM2 to the odometry plus the loop edges ``active`` (L,) selects, iterate, return (K,3)."""
        g = self.graph
        new, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        K = len(g.keys)
        if not self.n_keys:
            new.add(self._prior(g.dead_reckoning[0]))
            values.insert(0, to_pose2(g.dead_reckoning[0]))
        start = max(self.n_keys, 1)
        for k in range(start, K):  # new keyframes start at the latest estimate of the last one ∘ the odometry
            new.add(self._odometry(k - 1))
            values.insert(k, to_pose2(g.keys[k]))
        order = np.flatnonzero(active & self.has_factor & (self.slot < 0))
        for i in order:
            new.add(self.edges[i].factor)
        drop = ~active & (self.slot >= 0)
        remove = [int(j) for j in self.slot[drop]]
        self.slot[drop] = -1
        result = self.isam.update(new, values, remove)
        self.n_keys = K
        self.last_touched += result.getVariablesReeliminated()
        # the new factors' indices, in the order added (the odometry and prior first)
        index = list(result.getNewFactorsIndices())[new.size() - len(order):]
        self.slot[order] = np.asarray(index, int).reshape(-1)
        keys = from_values(self.isam.calculateEstimate(), K)
        for _ in range(g.iterations):
            self.last_touched += self.isam.update().getVariablesReeliminated()
            nxt = from_values(self.isam.calculateEstimate(), K)
            moved = np.abs(np.c_[nxt[:, :2] - keys[:, :2], G.wrap_angle(nxt[:, 2] - keys[:, 2])]).max()
            keys = nxt
            if moved < g.tolerance:
                break
        return keys


__all__ = ["GtsamSolver", "from_values", "to_pose2"]
