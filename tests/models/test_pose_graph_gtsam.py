"""The GTSAM back end of PoseGraph against the hand-written reference solver (the oracle: its own residual,
finite-difference Jacobians and reweighting): the same poses and the same loop edges on, batch and online, on the
drifting two-lap route of test_pose_graph.py with a wrong loop edge; iSAM2's incremental answer equals a batch
Levenberg-Marquardt solve of the same graph; gtsam.Pose2 speaks geometry's (x, y, theta)."""
from __future__ import annotations

import math

import gtsam
import numpy as np
import pytest

from esm_lit import geometry as G
from esm_lit.models.pose_graph import SOLVERS, PoseGraph
from esm_lit.models.pose_graph_gtsam import to_pose2
from esm_lit.models.pose_graph_reference import log_se2
from esm_lit.runtime.corrections import build_correction
from esm_lit.settings import CorrectionSettings
from esm_lit.settings.correction import POSE_GRAPH_BACKEND, POSE_GRAPH_BACKENDS

from test_pose_graph import _route  # the route of the reference tests (tests/models is on sys.path)

TIGHT = dict(iterations=50, tolerance=1e-8)  # both solvers converged, so they are compared at the optimum


def _assert_same(p: np.ndarray, q: np.ndarray, atol: float) -> None:
    np.testing.assert_allclose(p[:, :2], q[:, :2], atol=atol)
    np.testing.assert_allclose(G.wrap_angle(p[:, 2] - q[:, 2]), 0.0, atol=atol)


def _loops(truth: np.ndarray, seed: int = 3):
    """(a, t, z): the same place one lap earlier, registered to 5 cm / 0.6 deg, and a wrong match at t = 500."""
    rng = np.random.default_rng(seed)
    out = [(t - 200, t, G.relative(truth[t - 200], truth[t]) + rng.normal(0, [0.05, 0.05, 0.01]))
           for t in range(220, 801, 10)]
    out.append((30, 500, np.array([2.0, -1.0, 0.6])))
    return sorted(out, key=lambda e: e[1])


def _online(backend: str, every: int = 32, **kw):
    """Stream the route step by step, a solve after each new loop edge (as PoseGraphCorrection does); returns the
    graph and [(t, poses, active)] after every solve."""
    true_d, meas = _route()
    truth = G.integrate(true_d, np.zeros(3))
    loops = _loops(truth)
    g = PoseGraph(every=every, backend=backend, **kw)
    g.reset(np.array([0.5, -1.0, 0.3]))
    out = []
    for t in range(1, len(meas)):
        g.add_step(meas[t])
        new = [e for e in loops if e[1] == t]
        for a, b, z in new:
            g.add_loop(a, b, z)
        if new:
            g.optimize()
            out.append((t, g.poses(), g.active.copy()))
    return g, out


def test_pose2_is_geometrys_pose():
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-3, 3, (2, 50, 3))
    for x, y in zip(a, b):
        c = to_pose2(x).compose(to_pose2(y))
        np.testing.assert_allclose([c.x(), c.y(), c.theta()], G.compose(x, y), atol=1e-12)
        r = to_pose2(x).between(to_pose2(y))
        np.testing.assert_allclose([r.x(), r.y(), r.theta()], G.relative(x, y), atol=1e-12)
    e = rng.uniform(-3, 3, (200, 3))
    np.testing.assert_allclose(log_se2(e), [gtsam.Pose2.Logmap(to_pose2(x)) for x in e], atol=1e-9)


@pytest.mark.parametrize("every", [32, 8])
def test_gtsam_and_reference_agree_and_gate_off_the_same_wrong_edge(every):
    true_d, meas = _route()
    truth = G.integrate(true_d, np.zeros(3))
    solved = {}
    for backend in ("reference", "gtsam"):
        g = PoseGraph(every=every, backend=backend, **TIGHT)
        g.reset(np.zeros(3))
        for d in meas[1:]:
            g.add_step(d)
        for a, t, z in _loops(truth):
            g.add_loop(a, t, z)
        g.optimize(batch=True)
        solved[backend] = (g.poses(), g.active.copy())
    (p, on), (q, on_gtsam) = solved["reference"], solved["gtsam"]
    wrong = [i for i, (a, t, _) in enumerate(g.loops) if (a, t) == (30, 500)]
    assert not on[wrong].any() and on.sum() == len(on) - 1
    np.testing.assert_array_equal(on_gtsam, on)
    _assert_same(q, p, 1e-4)
    assert np.hypot(*(q[:, :2] - G.integrate(meas, np.zeros(3))[:, :2]).T).max() > 0.3  # the loops moved it


def test_online_isam2_follows_the_reference_and_ends_at_the_batch_solve():
    g, online = _online("gtsam", **TIGHT)
    _, oracle = _online("reference", **TIGHT)
    assert len(online) == len(oracle) > 20
    for (t, p, on), (_, q, on_ref) in zip(online, oracle):
        np.testing.assert_array_equal(on, on_ref, err_msg=f"loop edges in use after the solve at step {t}")
        _assert_same(p, q, 1e-4)
    assert not online[-1][2][[i for i, e in enumerate(g.loops) if e[:2] == (30, 500)]].any()  # the wrong edge, gated
    final = g.poses()
    g.smooth()  # Levenberg-Marquardt on the same graph, from the odometry
    _assert_same(g.poses(), final, 1e-5)


def test_default_iterations_agree_too_and_the_default_backend_is_gtsam():
    """With the shipped iteration budget and tolerance (1e-4 m / rad), the two still agree to 1e-4."""
    g, online = _online("gtsam")
    _, oracle = _online("reference")
    assert PoseGraph().backend == "gtsam" and g.backend == "gtsam"
    for (t, p, on), (_, q, on_ref) in zip(online, oracle):
        np.testing.assert_array_equal(on, on_ref)
        _assert_same(p, q, 1e-4)


def test_a_loop_within_one_keyframe_moves_nothing_but_is_gated():
    _, meas = _route(100)
    for backend in ("reference", "gtsam"):
        g = PoseGraph(every=64, backend=backend)
        g.reset(np.zeros(3))
        for d in meas[1:]:
            g.add_step(d)
        before = g.poses()
        g.add_loop(3, 40, G.relative(g.pose(3), g.pose(40)))        # agrees with the odometry
        g.add_loop(5, 50, np.array([1.0, 1.0, 1.0]))                # does not
        assert g.optimize() == 1 and list(g.active) == [True, False]
        np.testing.assert_allclose(g.poses(), before, atol=1e-6)


def test_a_backend_outside_the_list_is_named():
    assert tuple(SOLVERS) == POSE_GRAPH_BACKENDS and POSE_GRAPH_BACKEND == "gtsam"
    with pytest.raises(ValueError, match="backend='ceres'"):
        PoseGraph(backend="ceres")
    with pytest.raises(ValueError, match="model.corrector_kwargs.backend='ceres'"):
        CorrectionSettings(corrector="posegraph", corrector_kwargs={"backend": "ceres"}).validate()
    CorrectionSettings(corrector="posegraph", corrector_kwargs={"backend": "reference"}).validate()
    assert math.isfinite(PoseGraph(backend="reference").gate)


@pytest.mark.parametrize("backend", [None, "reference"])
def test_the_backend_reaches_the_graph_by_name(backend):
    kwargs = {"every": 4} if backend is None else {"every": 4, "backend": backend}
    pg = build_correction(CorrectionSettings(corrector="posegraph", corrector_kwargs=kwargs), None, 3.2)
    assert pg.graph.backend == (backend or "gtsam") and pg.graph.every == 4
    assert type(pg.graph.solver).__name__ == {"gtsam": "GtsamSolver", "reference": "ReferenceSolver"}[pg.graph.backend]


def test_a_reset_starts_a_fresh_isam2():
    """A second episode on the same graph object solves as a new graph does (no factor of the first one left)."""
    true_d, meas = _route(400, seed=5)
    truth = G.integrate(true_d, np.zeros(3))

    def episode(g: PoseGraph, start) -> np.ndarray:
        g.reset(start)
        for t in range(1, len(meas)):
            g.add_step(meas[t])
            if t >= 220 and t % 20 == 0:
                g.add_loop(t - 200, t, G.relative(truth[t - 200], truth[t]))
                g.optimize()
        return g.poses()

    g = PoseGraph(every=16)
    episode(g, np.zeros(3))
    second = episode(g, np.array([1.0, 2.0, -0.5]))
    _assert_same(second, episode(PoseGraph(every=16), np.array([1.0, 2.0, -0.5])), 1e-9)
    # this episode's factors only: the prior, the odometry of the keyframes solved so far, the loop edges
    assert g.solver.isam.getFactorsUnsafe().size() == 1 + (g.solver.n_keys - 1) + len(g.loops) and g.active.all()
