"""The grid planner (runtime/planner.py) on hand-made grids, against analytic lengths and a Dijkstra written here."""
from __future__ import annotations

import heapq
import math

import numpy as np

from esm_lit.runtime import planner as P


def _oracle(ok: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Plain heapq Dijkstra over 8-connected standable cells, diagonals only past two standable corners."""
    ok = ok.copy()
    ok[start] = True
    H, W = ok.shape
    d = np.full((H, W), np.inf)
    d[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        du, (r, c) = heapq.heappop(heap)
        if du > d[r, c]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= rr < H and 0 <= cc < W) or not ok[rr, cc]:
                    continue
                if dr and dc and not (ok[r + dr, c] and ok[r, c + dc]):
                    continue
                nd = du + (math.sqrt(2) if dr and dc else 1.0)
                if nd < d[rr, cc] - 1e-12:
                    d[rr, cc] = nd
                    heapq.heappush(heap, (nd, (rr, cc)))
    return d


def test_straight_corridor_has_the_analytic_length():
    belief = np.zeros((9, 30))
    belief[3:6, 1:29] = 1.0  # a corridor 3 cells wide
    ok = P.standable(belief, radius_cells=1.0)
    assert ok[4, 2:28].all() and not ok[3].any() and not ok[5].any()  # only the centre line keeps 1 cell clear
    (path,) = P.plan(ok, (4, 2), [(4, 27)])
    assert P.path_length(path) == 25.0 and (path[:, 0] == 4).all()
    assert P.path_is_safe(path, ok)


def test_a_gap_narrower_than_the_agent_has_no_path():
    belief = np.ones((21, 21))
    belief[10, :] = 0.0
    belief[10, 9:12] = 1.0  # a 3-cell gap in the wall
    goal = (18, 10)
    assert P.plan(P.standable(belief, 1.4), (2, 10), [goal])[0] is not None   # diameter 2.8 cells: fits
    assert P.plan(P.standable(belief, 1.6), (2, 10), [goal])[0] is None       # diameter 3.2 cells: does not


def test_a_false_free_cell_in_a_wall_makes_the_executed_plan_fail():
    true = np.ones((15, 15))
    true[7, :] = 0.0  # a solid wall
    believed = true.copy()
    believed[7, 7] = 1.0  # the map thinks there is a door
    (path,) = P.plan(P.standable(believed, 0.0), (1, 7), [(13, 7)])
    assert path is not None and P.path_length(path) == 12.0
    assert not P.path_is_safe(path, P.standable(true, 0.0))
    assert P.plan(P.standable(true, 0.0), (1, 7), [(13, 7)])[0] is None


def test_diagonal_steps_do_not_cut_a_wall_corner():
    ok = np.array([[1, 0], [0, 1]], dtype=bool)
    assert P.plan(ok, (0, 0), [(1, 1)])[0] is None
    assert not P.path_is_safe(np.array([[0, 0], [1, 1]]), ok)


def test_random_grids_match_the_oracle():
    rng = np.random.default_rng(0)
    for trial in range(5):
        belief = rng.random((25, 31))
        ok = P.standable(belief, radius_cells=0.0 if trial < 3 else 1.0, threshold=0.35)
        start = (12, 15)
        want = _oracle(ok, start)
        got, pred = P.distances(ok, start)
        assert np.array_equal(np.isinf(got), np.isinf(want))
        np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], atol=1e-9)
        goals = np.argwhere(np.isfinite(want))[:: 7]
        for g, path in zip(goals, P.plan(ok, start, goals)):
            assert tuple(path[0]) == start and tuple(path[-1]) == tuple(g)
            assert abs(P.path_length(path) - want[tuple(g)]) < 1e-9
            okk = ok.copy()
            okk[start] = True
            assert P.path_is_safe(path, okk)
            assert (np.abs(np.diff(path, axis=0)) <= 1).all()


def test_standable_thresholds_at_half_and_keeps_the_radius():
    belief = np.full((11, 11), 0.5)
    belief[5, 5] = 0.49
    assert P.standable(belief, 0.0).sum() == 120
    ok = P.standable(belief, 2.0)
    d = np.hypot(*np.meshgrid(np.arange(11) - 5, np.arange(11) - 5, indexing="ij"))
    assert np.array_equal(ok, d >= 2.5)
    assert P.standable(np.ones((4, 4)), 3.0).all()  # nothing known to be a wall
