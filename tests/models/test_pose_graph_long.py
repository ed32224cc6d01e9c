"""PoseGraph over a long route: ``retire_after`` (a loop edge gated off by that many consecutive online solves is
not tried again online) gives the reference's answers on the two-lap test route, both back ends honour it alike,
and with it the later iSAM2 solves re-eliminate fewer keyframes (without it every solve puts every gated outlier
back), a bounded number once relinearisation is off too; the accessors ``latest`` and
``poses(start, stop)`` equal the rows of ``poses()``."""
from __future__ import annotations

import math

import numpy as np
import pytest

from esm_lit import geometry as G
from esm_lit.models.pose_graph import PoseGraph
from esm_lit.runtime.corrections import build_correction
from esm_lit.settings import CorrectionSettings

from test_pose_graph import _route
from test_pose_graph_gtsam import _assert_same, _online


@pytest.mark.slow
def test_retiring_gated_edges_gives_the_reference_answers_on_the_test_route():
    _, oracle = _online("reference")                     # the default: every edge tried at every solve
    _, retired_ref = _online("reference", retire_after=2)
    g, retired = _online("gtsam", retire_after=2)
    assert g.retired.sum() == 1 and len(retired) == len(oracle) > 20
    for (t, p, on), (_, q, on_ref), (_, r, on_r) in zip(retired, oracle, retired_ref):
        np.testing.assert_array_equal(on, on_ref, err_msg=f"loop edges in use after the solve at step {t}")
        np.testing.assert_array_equal(on_r, on_ref)
        _assert_same(p, q, 1e-4)
        _assert_same(r, q, 1e-4)
    final = g.poses()
    assert g.smooth() == len(g.loops) - 1                 # the batch solve tries the retired edge again, gates it
    _assert_same(g.poses(), final, 1e-4)


def _long_route(n: int, seed: int = 1):
    """Laps of the 200-step circle; from the second lap a loop edge every 10 steps to one lap earlier (2 cm /
    0.3 deg of noise), one in 8 of them wrong by 1.5 m / 30 deg."""
    true_d, meas = _route(n, seed)
    truth = G.integrate(true_d, np.zeros(3))
    rng = np.random.default_rng(seed)
    loops = {}
    for i, t in enumerate(range(210, n, 10)):
        z = G.relative(truth[t - 200], truth[t]) + rng.normal(0, [0.02, 0.02, math.radians(0.3)])
        loops[t] = z + (np.array([1.5, -1.5, math.radians(30)]) if i % 8 == 3 else 0.0)
    return meas, loops


def _touched(meas, loops, **kw) -> np.ndarray:
    """(solves, 2): (step, variables iSAM2 re-eliminated) of every online solve, a solve after each new edge."""
    g = PoseGraph(every=16, **kw)
    g.reset(np.zeros(3))
    out = []
    for t in range(1, len(meas)):
        g.add_step(meas[t])
        if t in loops:
            g.add_loop(t - 200, t, loops[t])
            g.optimize()
            out.append((t, g.solver.last_touched))
            assert np.isclose(g.latest(), g.poses()[-1]).all()
    bad = [i for i in range(len(g.loops)) if i % 8 == 3]
    assert not g.active[bad].any() and g.active.sum() == len(g.loops) - len(bad)
    return np.asarray(out)


@pytest.mark.slow
def test_later_solves_re_eliminate_fewer_keyframes_once_outliers_retire():
    """Without ``retire_after`` every solve puts the gated outliers back (and removes them again); with it only the
    new edges enter, and with relinearisation off too (threshold 1 m / rad) the re-eliminated part is bounded by
    the lap the new edges span, however long the route."""
    meas, loops = _long_route(2400)
    kept, retire = _touched(meas, loops), _touched(meas, loops, retire_after=2)
    flat = _touched(meas, loops, retire_after=2, relinearize_threshold=1.0)
    early = lambda x: x[(x[:, 0] >= 1000) & (x[:, 0] < 1400), 1].mean()  # noqa: E731 (laps 6-7)
    late = lambda x: x[x[:, 0] >= 2000, 1].mean()  # noqa: E731 (the last two laps)
    assert late(flat) <= 1.5 * early(flat)
    assert late(retire) < 0.5 * late(kept) and early(retire) < 0.5 * early(kept)


def test_latest_and_a_range_of_poses_are_rows_of_poses():
    _, meas = _route(300)
    g = PoseGraph(every=7)
    g.reset(np.array([1.0, -2.0, 0.4]))
    for d in meas[1:]:
        g.add_step(d)
    g.add_loop(10, 250, G.relative(g.pose(10), g.pose(250)) + 0.05)
    g.optimize()
    full = g.poses()
    np.testing.assert_array_equal(g.latest(), full[-1])
    np.testing.assert_array_equal(g.poses(100, 140), full[100:140])
    assert g.poses(5, 5).shape == (0, 3)
    with pytest.raises(ValueError, match="steps 10..400"):
        g.poses(10, 400)
    with pytest.raises(ValueError, match="retire_after=-1"):
        PoseGraph(retire_after=-1)
    with pytest.raises(ValueError, match="relinearize_threshold=0"):
        PoseGraph(relinearize_threshold=0)


def test_the_long_route_settings_reach_the_graph_by_name():
    kw = {"retire_after": 3, "relinearize_threshold": 0.01, "partial_relinearization": True}
    g = build_correction(CorrectionSettings(corrector="posegraph", corrector_kwargs=kw), None, 3.2).graph
    assert (g.retire_after, g.relinearize_threshold, g.partial_relinearization) == (3, 0.01, True)
    d = PoseGraph(tolerance=2e-4)
    assert (d.retire_after, d.relinearize_threshold, d.partial_relinearization) == (0, 2e-4, False)
