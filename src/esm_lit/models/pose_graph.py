"""An SE(2) pose graph over the HDU's trajectory, closed by registered loop closures (``corrector: posegraph``).

Our variant of the GU's map correction, beside the paper's learned 3D-CNN: instead of learning to repair the
global map, repair the *trajectory* and redraw the map from it (the memory is rebuilt by replaying the BVU's
observations at the corrected poses, ``ESMNCore``).

Unknowns are keyframe poses X_k, k = 0..K-1, the pose of step k * ``every`` (world frame, metres / radians; X_0 is
held at its start value). Step s sits at X_{k(s)} ∘ O_s with O_s the measured egomotion composed from keyframe
k(s) to s (fixed). Edges, residual ``Log(z^-1 ∘ p)`` (the SE(2) logarithm, m, m, rad) of the predicted relative
pose p against the measured one z:
* odometry, keyframe k -> k + 1: z = the composed measured egomotion, covariance propagated step by step from the
  per-step noise ``std_i = noise * |delta_i| + floor_i`` (the HDU's model, sim/noise.py);
* loop closure, step a -> step t: z = the registered relative pose (ViewRegistration), std ``loop_std``
  (metres, metres, radians), with a Cauchy robust kernel; after convergence, loop edges whose chi-square exceeds
  ``gate`` are switched off and the graph is solved again, so a wrong registration does not bend the trajectory.

This class keeps the graph (keyframes, offsets, edges) and the estimates; ``backend`` solves it:
* ``"gtsam"`` (default, models/pose_graph_gtsam.py): GTSAM's factor graph, iSAM2 updated incrementally by the
  online ``optimize()``, Levenberg-Marquardt for a batch solve (``smooth()``);
* ``"reference"`` (models/pose_graph_reference.py): the hand-written dense Gauss-Newton, kept as the test oracle
  of the GTSAM graph (tests/models/test_pose_graph_gtsam.py).
Costs of both: docs/notes/2026-12-19-gtsam-pose-graph.md.
"""
from __future__ import annotations

import math

import numpy as np

from esm_lit import geometry as G
from esm_lit.models.pose_graph_gtsam import GtsamSolver
from esm_lit.models.pose_graph_reference import ReferenceSolver
from esm_lit.settings.correction import POSE_GRAPH_BACKEND

#: backend name -> its solver class (``solver(graph)``: ``reset()``, ``solve(batch) -> (keys (K,3), active (L,))``)
#: (its names are settings' POSE_GRAPH_BACKENDS, which the settings check before a graph is built)
SOLVERS = {"gtsam": GtsamSolver, "reference": ReferenceSolver}


class _Rows:
    """A growing (n,3) float64 array (amortised O(1) append; ``view`` is the first n rows, no copy)."""

    def __init__(self, first: np.ndarray):
        self._a = np.empty((64, 3))
        self._a[0] = first
        self.n = 1

    def append(self, row: np.ndarray) -> None:
        if self.n == len(self._a):
            self._a = np.concatenate([self._a, np.empty_like(self._a)])
        self._a[self.n] = row
        self.n += 1

    def set(self, rows: np.ndarray) -> None:
        """Overwrite the first len(rows) rows."""
        self._a[:len(rows)] = rows

    @property
    def view(self) -> np.ndarray:
        return self._a[:self.n]


class PoseGraph:
    """Online pose graph of one episode (see the module docstring).

    every: steps per keyframe; noise, floor_m, floor_deg: the per-step odometry noise model; loop_std (3,): std of
    a registered loop closure (m, m, rad); cauchy: scale of the robust kernel (in std units); gate: chi-square
    (3 dof) above which a loop edge is dropped; iterations: at most that many Gauss-Newton steps (reference) or
    further iSAM2 updates (GTSAM online) in each of a solve's two passes (all edges on, gated); GTSAM's batch
    Levenberg-Marquardt runs to convergence; tolerance: a pass stops once no keyframe moves by more than that
    (m / rad; also iSAM2's relinearisation threshold unless relinearize_threshold is set). register_every, solve_every: the schedule ESMNCore keeps
    (at most one registration / one solve per that many steps). backend: ``gtsam`` | ``reference`` (module
    docstring). retire_after: 0 (default) = every online solve tries every loop edge afresh; N > 0 = a loop edge
    gated off by N consecutive online solves is no longer tried online (it stays off; a batch solve still tries
    it), so an outlier that stays wrong stops costing a re-solve at every solve (an answer-changing setting: an
    edge wrongly gated N times early on is lost to the online solves). relinearize_threshold: iSAM2 relinearises a
    keyframe whose update exceeds it (m / rad; None, the default: ``tolerance``); larger: fewer keyframes
    relinearised and re-eliminated per solve, the rest kept at their linearisation (answer-changing, at second
    order in the update). partial_relinearization: iSAM2 checks for relinearisation only the part of the tree an
    update reaches (GTSAM's ``enablePartialRelinearizationCheck``; default False; answer-changing, slightly).
    """

    def __init__(self, every: int = 32, noise: float = 0.15, floor_m: float = 0.005, floor_deg: float = 0.2,
                 loop_std=(0.2, 0.2, math.radians(4.0)), cauchy: float = 2.0, gate: float = 16.27,
                 iterations: int = 6, register_every: int = 2, solve_every: int = 2, tolerance: float = 1e-4,
                 backend: str = POSE_GRAPH_BACKEND, retire_after: int = 0,
                 relinearize_threshold: float | None = None, partial_relinearization: bool = False):
        if every < 1:
            raise ValueError(f"every={every} must be >= 1 step")
        if noise < 0 or floor_m <= 0 or floor_deg <= 0:
            raise ValueError(f"noise={noise} must be >= 0, floor_m={floor_m} and floor_deg={floor_deg} > 0")
        loop_std = np.asarray(loop_std, np.float64).reshape(3)
        if not (loop_std > 0).all() or cauchy <= 0 or gate <= 0 or iterations < 1 or tolerance <= 0:
            raise ValueError("loop_std, cauchy, gate, tolerance must be > 0 and iterations >= 1")
        if register_every < 1 or solve_every < 1:
            raise ValueError(f"register_every={register_every} and solve_every={solve_every} must be >= 1 step")
        if backend not in SOLVERS:
            raise ValueError(f"backend={backend!r}: choose one of {list(SOLVERS)}")
        if int(retire_after) != retire_after or retire_after < 0:
            raise ValueError(f"retire_after={retire_after} must be an integer >= 0 solves")
        self.retire_after = int(retire_after)
        if relinearize_threshold is not None and not relinearize_threshold > 0:
            raise ValueError(f"relinearize_threshold={relinearize_threshold} must be > 0 (m / rad) or None")
        self.relinearize_threshold = float(tolerance if relinearize_threshold is None else relinearize_threshold)
        self.partial_relinearization = bool(partial_relinearization)
        self.register_every, self.solve_every = int(register_every), int(solve_every)
        self.every, self.noise = int(every), float(noise)
        self.floor = np.array([floor_m, floor_m, math.radians(floor_deg)])
        self.loop_std = loop_std
        self.loop_info = 1.0 / loop_std ** 2
        self.cauchy, self.gate, self.iterations = float(cauchy), float(gate), int(iterations)
        self.tolerance, self.backend = float(tolerance), backend
        self.solver = SOLVERS[backend](self)
        self.reset(np.zeros(3))

    def reset(self, start_pose) -> None:
        """A new episode whose step 0 is at ``start_pose`` (3,) (after step 0's own egomotion)."""
        start = np.asarray(start_pose, np.float64).reshape(3)
        self._keys, self._dead, self._offsets = _Rows(start), _Rows(start), _Rows(np.zeros(3))  # X_k, odometry X_k, O_s
        self.cov = np.zeros((3, 3))                                           # of O_s, the current step
        self.odo: list[tuple[np.ndarray, np.ndarray]] = []                    # (z, info) keyframe k -> k + 1
        self.loops: list[tuple[int, int, np.ndarray]] = []                    # (a, t, z)
        self.active = np.zeros(0, bool)                                       # loop edges in use
        self.gated_for = np.zeros(0, int)      # consecutive online solves that gated each loop edge off
        self.solver.reset()

    @property
    def keys(self) -> np.ndarray:
        """(K,3) the current keyframe estimates X_k (a view: do not keep it across ``add_step``)."""
        return self._keys.view

    @property
    def dead_reckoning(self) -> np.ndarray:
        """(K,3) the keyframes by dead reckoning alone."""
        return self._dead.view

    @property
    def offsets(self) -> np.ndarray:
        """(S,3) O_s, each step's measured pose in its keyframe's frame."""
        return self._offsets.view

    @property
    def retired(self) -> np.ndarray:
        """(L,) bool: the loop edges an online solve no longer tries (gated off in ``retire_after`` consecutive
        online solves; none when ``retire_after`` = 0)."""
        if not self.retire_after:
            return np.zeros(len(self.loops), bool)
        return self.gated_for >= self.retire_after

    def __len__(self) -> int:
        return self._offsets.n

    def add_step(self, delta) -> None:
        """Append step s = len(self) with measured egomotion ``delta`` (3,) from step s - 1."""
        d = np.asarray(delta, np.float64).reshape(3)
        s = self._offsets.n
        std = self.noise * np.abs(d) + self.floor
        prev = self._offsets.view[-1]
        if s % self.every == 0:  # a new keyframe: close the odometry edge of the last one
            z = G.compose(prev, d)
            cov = self._propagate(prev, d, self.cov, std)
            self.odo.append((z, np.linalg.inv(cov + 1e-12 * np.eye(3))))
            self._keys.append(G.compose(self._keys.view[-1], z))
            self._dead.append(G.compose(self._dead.view[-1], z))
            self._offsets.append(np.zeros(3))
            self.cov = np.zeros((3, 3))
        else:
            self.cov = self._propagate(prev, d, self.cov, std)
            self._offsets.append(G.compose(prev, d))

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
        if not 0 <= a < t < len(self):
            raise ValueError(f"loop edge {a} -> {t} must satisfy 0 <= a < t < {len(self)} steps")
        self.loops.append((int(a), int(t), np.asarray(rel, np.float64).reshape(3).copy()))
        self.active = np.append(self.active, True)
        self.gated_for = np.append(self.gated_for, 0)

    def pose(self, s: int) -> np.ndarray:
        """(3,) the current estimate of step s."""
        return G.compose(self.keys[s // self.every], self.offsets[s])

    def odometry_pose(self, s: int) -> np.ndarray:
        """(3,) step s by dead reckoning alone (the loop edges ignored)."""
        return G.compose(self.dead_reckoning[s // self.every], self.offsets[s])

    def latest(self) -> np.ndarray:
        """(3,) the current estimate of the newest step (what a caller needs after a solve; O(1))."""
        return self.pose(len(self) - 1)

    def poses(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """(stop - start, 3) the current estimates of steps start..stop-1 (default: every step)."""
        stop = len(self) if stop is None else stop
        if not 0 <= start <= stop <= len(self):
            raise ValueError(f"steps {start}..{stop} must lie within 0..{len(self)}")
        k = np.arange(start, stop) // self.every
        return G.compose(self.keys[k], self.offsets[start:stop])

    def edges(self, active: np.ndarray):
        """(ka, oa, kb, ob, z, info (E,3,3), is_loop (E,)) of the odometry edges and the loop edges ``active`` (L,)
        selects: edge from X_ka ∘ O_a to X_kb ∘ O_b measured as z (E,3)."""
        n = len(self.odo)
        ia, ib = list(range(n)), list(range(1, n + 1))
        oa, ob = [np.zeros(3)] * n, [np.zeros(3)] * n
        z = [e[0] for e in self.odo]
        info = [e[1] for e in self.odo]
        loops = [e for e, on in zip(self.loops, active) if on]
        for a, t, r in loops:
            ia.append(a // self.every), ib.append(t // self.every)
            oa.append(self.offsets[a]), ob.append(self.offsets[t])
            z.append(r), info.append(np.diag(self.loop_info))
        is_loop = np.r_[np.zeros(n, bool), np.ones(len(loops), bool)]
        return (np.asarray(ia, int), np.asarray(oa).reshape(-1, 3), np.asarray(ib, int), np.asarray(ob).reshape(-1, 3),
                np.asarray(z).reshape(-1, 3), np.asarray(info).reshape(-1, 3, 3), is_loop)

    # -- solving --------------------------------------------------------------------------------------------
    def optimize(self, batch: bool = False) -> int:
        """Solve the graph with every loop edge, then switch off the loop edges whose chi-square exceeds ``gate``
        and solve again. Each call decides afresh from all the edges (an early decision taken on few edges is not
        kept). ``batch=False`` (online): GTSAM updates its iSAM2 with the keyframes and loop edges added since the
        last call; ``batch=True``: a solve of the whole graph from the dead-reckoned trajectory (GTSAM:
        Levenberg-Marquardt; the reference solver always solves so). Returns the number of loop edges in use."""
        if not self.loops:
            return 0
        keys, self.active = self.solver.solve(batch)
        self._keys.set(np.asarray(keys, np.float64).reshape(-1, 3))
        if not batch:
            self.gated_for = np.where(self.active, 0, self.gated_for + 1)
        return int(self.active.sum())

    def smooth(self) -> int:
        """The final ("smoothed") solve: ``optimize(batch=True)``."""
        return self.optimize(batch=True)


__all__ = ["PoseGraph", "SOLVERS"]
