"""PoseGraph: dead reckoning without loops, the odometry covariance against Monte Carlo, loop closures with known
relative poses straighten a drifting trajectory, and a wrong loop edge is switched off."""
from __future__ import annotations

import math

import numpy as np
import pytest

from esm_lit import geometry as G
from esm_lit.models.pose_graph import PoseGraph


def _route(n: int = 801, seed: int = 0):
    """Two laps of a circle of 200 steps (0.08 m, 1.8 deg per step); true and 15 %-noisy egomotion (row 0 = 0)."""
    rng = np.random.default_rng(seed)
    d = np.tile([0.08, 0.0, 2 * math.pi / 200], (n, 1))
    d[0] = 0
    m = d + rng.standard_normal(d.shape) * 0.15 * np.abs(d)
    m[0] = 0
    return d, m


def _graph(meas, start, **kw) -> PoseGraph:
    g = PoseGraph(**kw)
    g.reset(start)
    for d in meas[1:]:
        g.add_step(d)
    return g


def test_without_loops_the_graph_is_dead_reckoning():
    _, meas = _route(300)
    start = np.array([1.0, -2.0, 0.4])
    g = _graph(meas, start, every=7)
    dead = G.integrate(meas, start)
    np.testing.assert_allclose(g.poses(), dead, atol=1e-9)
    assert g.optimize() == 0
    np.testing.assert_allclose(g.pose(123), dead[123], atol=1e-9)
    np.testing.assert_allclose(g.odometry_pose(299), dead[299], atol=1e-9)


def test_odometry_covariance_matches_monte_carlo():
    """The propagated covariance of one keyframe edge against 20,000 noisy replays of its 16 steps."""
    d, _ = _route(17)
    g = PoseGraph(every=16, noise=0.15, floor_m=0.01, floor_deg=0.5)
    g.reset(np.zeros(3))
    for x in d[1:]:
        g.add_step(x)
    z, info = g.odo[0]
    rng = np.random.default_rng(1)
    std = 0.15 * np.abs(d[1:]) + np.array([0.01, 0.01, math.radians(0.5)])
    samples = d[1:][None] + rng.standard_normal((20_000, 16, 3)) * std[None]
    end = np.zeros((20_000, 3))
    for k in range(16):
        end = G.compose(end, samples[:, k])
    emp = np.cov((end - z).T)
    np.testing.assert_allclose(np.linalg.inv(info), emp, rtol=0.1, atol=2e-6)


def test_loop_edges_straighten_a_drifting_trajectory_and_a_wrong_edge_is_switched_off():
    true_d, meas = _route()
    start = np.array([0.0, 0.0, 0.0])
    truth, dead = G.integrate(true_d, start), G.integrate(meas, start)
    rng = np.random.default_rng(3)
    g = _graph(meas, start)
    for t in range(220, 801, 10):  # the same place one lap earlier, registered to 5 cm / 0.6 deg
        a = t - 200
        g.add_loop(a, t, G.relative(truth[a], truth[t]) + rng.normal(0, [0.05, 0.05, 0.01]))
    g.add_loop(30, 500, np.array([2.0, -1.0, 0.6]))  # a wrong match
    assert g.optimize() == len(g.loops) - 1 and not g.active[-1]
    est = g.poses()
    err = lambda p: np.hypot(*(p[:, :2] - truth[:, :2]).T)  # noqa: E731
    assert err(dead).max() > 0.5
    assert err(est).max() < 0.35 * err(dead).max()
    head = lambda p: np.degrees(np.abs(G.wrap_angle(p[-1, 2] - truth[-1, 2])))  # noqa: E731
    assert head(est) < 0.5 * head(dead) or head(est) < 1.0
    # another solve decides afresh from the odometry: same answer
    g.optimize()
    np.testing.assert_allclose(g.poses(), est, atol=1e-6)


def test_bad_edges_and_settings_name_the_problem():
    g = _graph(_route(20)[1], np.zeros(3))
    with pytest.raises(ValueError, match="0 <= a < t < 20"):
        g.add_loop(5, 25, np.zeros(3))
    with pytest.raises(ValueError, match="every"):
        PoseGraph(every=0)
    with pytest.raises(ValueError, match="floor_m"):
        PoseGraph(floor_m=0.0)


def test_posegraph_kwargs_reach_the_graph_and_the_registration_by_name():
    from esm_lit.runtime.parts import build_core, build_parts

    h = dict(memory="world", memory_size=100, corrector="posegraph", place_net="small", image_size=32,
             corrector_kwargs={"register_every": 2, "every": 8, "max_turn_deg": 20.0})
    core = build_core(build_parts(h), h)
    assert (core.correction.graph.register_every, core.correction.graph.every) == (2, 8)
    assert core.correction.registration.fraction == 1.0 and len(core.correction.registration.eps) == 21 * 17 * 17
    with pytest.raises(ValueError, match="corrector_kwargs.evry"):
        build_core(build_parts(h), {**h, "corrector_kwargs": {"evry": 8}})
