"""The loop-closure search through the spatial hash of stored places (``PlaceGrid``) finds what the brute-force scan
over every stored step finds: the same admissible set, scores and matches, on routes that revisit, sit on cell
borders and at exactly the gate's radius."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from esm_lit.models.pu import pair_distance
from esm_lit.runtime.loop_closure import LoopClosureDetector, PlaceGrid
from esm_lit.runtime.sequence_matching import SequenceSpec


def _sim(q, m):
    return 1.0 / (1.0 + pair_distance(m, q.reshape(1, -1).expand_as(m), "mse"))


def _scan(xy: np.ndarray, t: int, radius_m: float, recent_window: int) -> np.ndarray:
    """The oracle: every stored step of the recency prefix within the radius, by a scan of all of them."""
    m = min(t, t - recent_window + 1)
    if m <= 0:
        return np.zeros(0, np.int64)
    d2 = ((xy[:m] - xy[t]) ** 2).sum(-1)
    return np.flatnonzero(d2 < radius_m ** 2)


def _route(T: int, seed: int, radius_m: float) -> np.ndarray:
    """A bounded random walk (revisits), with steps snapped onto cell borders and points at exactly the radius."""
    rng = np.random.default_rng(seed)
    xy = np.cumsum(rng.normal(scale=0.3, size=(T, 2)), 0)
    xy = np.mod(xy, 12.0) - 6.0  # fold into a 12 m square: every place is revisited
    cell = radius_m / 2
    snap = rng.random(T) < 0.2
    xy[snap] = np.round(xy[snap] / cell) * cell  # on the grid's cell corners and borders
    for t in range(50, T, 37):  # exactly radius_m from an earlier step along an axis
        xy[t] = xy[t - 40] + np.array([radius_m, 0.0])
    return xy


@pytest.mark.parametrize("radius_m,seed", [(1.0, 0), (np.sqrt(10.0), 1), (0.37, 2)])
def test_grid_search_equals_the_scan_over_every_stored_step(radius_m, seed):
    T, window = 700, 25
    xy = _route(T, seed, radius_m)
    rng = np.random.default_rng(seed + 10)
    desc = torch.from_numpy(rng.normal(size=(T, 12))).float()
    det = LoopClosureDetector(_sim, radius_m=radius_m, recent_window=window, alpha=0.25)
    admissible = 0
    for t in range(T):
        idx = _scan(xy, t, radius_m, window)
        got = det._grid.near(xy[t], radius_m, max(0, min(t, t - window + 1)))
        assert set(idx) <= set(got) and (np.diff(got) > 0).all()  # a superset, ascending
        want = (0.0, -1)
        if idx.size:
            sims = _sim(desc[t], desc[torch.from_numpy(idx)])
            best = int(torch.argmax(sims))
            want = (max(float(sims[best]), 0.0), int(idx[best]))
        admissible += idx.size
        assert det.query(desc[t], xy[t]) == want
        det.step(desc[t], xy[t])
    assert admissible > T  # the walk revisits: admissible steps on most queries
    assert det.recalled.dtype == np.int64 and len(det.scores) == T


def test_grid_search_with_sequences_equals_the_scan():
    """With a SequenceSpec the grid narrows the same admissible set the sequence similarity is computed on."""
    T, window, radius_m = 400, 30, 1.2
    xy = _route(T, 3, radius_m)
    rng = np.random.default_rng(4)
    desc = torch.from_numpy(rng.normal(size=(T, 8))).float()
    motion = np.c_[rng.uniform(0, 0.1, T), np.zeros(T), rng.uniform(-0.1, 0.1, T)]
    spec = SequenceSpec(length=4, step_m=0.2)
    det = LoopClosureDetector(_sim, radius_m=radius_m, recent_window=window, alpha=2.0, sequence=spec)
    for t in range(T):
        idx = _scan(xy, t, radius_m, window)
        score, match = det.query(desc[t], xy[t], motion[t])
        if idx.size == 0:
            assert (score, match) == (0.0, -1)
        else:
            sims = det._sequence_similarity(desc[t], idx, det._next_progress(motion[t]))
            best = int(torch.argmax(sims))
            assert (score, match) == (max(float(sims[best]), 0.0), int(idx[best]))
        det.step(desc[t], xy[t], motion[t])


def test_place_grid_refuses_a_bad_cell():
    with pytest.raises(ValueError, match="cell_m"):
        PlaceGrid(0.0)


def _capped_scan(xy: np.ndarray, t: int, radius_m: float, recent_window: int, cap: int) -> np.ndarray:
    """The oracle of ``place_cap``: per cell of radius_m / 2, the newest ``cap`` steps of the recency prefix, then
    the distance test, by a scan of every stored step."""
    m = min(t, t - recent_window + 1)
    if m <= 0:
        return np.zeros(0, np.int64)
    ij = np.floor(xy[:m] / (radius_m / 2)).astype(np.int64)
    ids = ij[:, 0] * 100_003 + ij[:, 1]
    order = np.lexsort((-np.arange(m), ids))  # by cell, newest first
    starts = np.r_[0, np.flatnonzero(np.diff(ids[order])) + 1]
    rank = np.arange(m) - np.repeat(starts, np.diff(np.r_[starts, m]))  # 0 = the newest step of its cell
    keep = np.zeros(m, bool)
    keep[order[rank < cap]] = True
    d2 = ((xy[:m] - xy[t]) ** 2).sum(-1)
    return np.flatnonzero(keep & (d2 < radius_m ** 2))


@pytest.mark.parametrize("cap", [1, 6])
def test_place_cap_searches_the_newest_steps_of_each_place(cap):
    T, window, radius_m = 600, 25, 1.0
    xy = _route(T, 5, radius_m)
    desc = torch.from_numpy(np.random.default_rng(6).normal(size=(T, 12))).float()
    det = LoopClosureDetector(_sim, radius_m=radius_m, recent_window=window, alpha=0.25, place_cap=cap)
    full = LoopClosureDetector(_sim, radius_m=radius_m, recent_window=window, alpha=0.25)
    fewer = 0
    for t in range(T):
        idx = _capped_scan(xy, t, radius_m, window, cap)
        want = (0.0, -1)
        if idx.size:
            sims = _sim(desc[t], desc[torch.from_numpy(idx)])
            best = int(torch.argmax(sims))
            want = (max(float(sims[best]), 0.0), int(idx[best]))
        fewer += idx.size < _scan(xy, t, radius_m, window).size
        assert det.query(desc[t], xy[t]) == want
        det.step(desc[t], xy[t])
        full.step(desc[t], xy[t])
    assert fewer > 0  # the cap did bound the search on this route
    assert len(det._grid) < len(full._grid) == T  # and the index dropped what no query reaches
    assert det.stored == len(det._grid) < full.stored == T  # and so did the descriptor store


def test_place_cap_needs_the_closeness_gate_and_a_positive_count():
    with pytest.raises(ValueError, match="place_cap needs the closeness gate"):
        LoopClosureDetector(_sim, radius_m=None, place_cap=4)
    with pytest.raises(ValueError, match="cap=0"):
        LoopClosureDetector(_sim, radius_m=1.0, place_cap=0)


def test_place_cap_bounds_the_store_by_the_places_visited():
    """On a long route that keeps revisiting, the store holds at most (occupied place cells x cap) steps plus the
    recency window's, at every step; the evicted steps are exactly those outside the newest ``cap`` of each cell
    below the recency window (the oracle, by a numpy scan), and each is reported once."""
    T, window, radius_m, cap = 3000, 25, 1.0, 2
    xy = _route(T, 7, radius_m)
    desc = torch.from_numpy(np.random.default_rng(8).normal(size=(T, 6))).float()
    det = LoopClosureDetector(_sim, radius_m=radius_m, recent_window=window, alpha=2.0, place_cap=cap)
    ij = np.floor(xy / (radius_m / 2)).astype(np.int64)
    evicted: list[int] = []
    cells: set[tuple[int, int]] = set()
    most = 0
    for t in range(T):
        det.step(desc[t], xy[t])
        evicted += det.pop_evicted()
        cells.add(tuple(ij[t]))
        assert det.stored <= len(cells) * cap + window
        most = max(most, det.stored)
    assert det.stored < T / 2 and det._desc.shape[0] <= 2 * most  # bounded: the rows are reused
    floor = (T - 1) + 2 - window
    ids = ij[:, 0] * 100_003 + ij[:, 1]
    keep = np.ones(T, bool)
    for c in np.unique(ids[:floor]):
        old = np.flatnonzero(ids[:floor] == c)
        keep[old[:-cap]] = False
    assert sorted(evicted) == np.flatnonzero(~keep).tolist()
    assert det.stored == keep.sum()
    # the held rows are the descriptors of the kept steps
    rows = {tuple(np.round(r, 5)) for r in det.descriptors.numpy()[: det._slots]} - \
        {tuple(np.round(r, 5)) for r in det.descriptors.numpy()[det._free]}
    assert rows == {tuple(np.round(r, 5)) for r in desc.numpy()[keep]}


def test_place_cap_is_a_setting_of_the_stream_and_drops_the_registration_views():
    """``place_cap`` reaches the stream's detector from the settings (None by default; a bad value is refused by
    name), and the pose-graph correction holds the views of the steps the store still holds (plus those the last
    step evicted, its match among them) only."""
    from esm_lit.runtime.parts import build_core, build_parts, esmn_settings

    base = dict(memory="world", memory_size=120, pu_dim=16, store_embeddings=False, loop_closure=True,
                alpha=1.0, corrector="posegraph", recent_window=5, radius_m=1.0,
                corrector_kwargs={"max_turn_deg": 4.0, "max_shift_m": 0.48})  # a small search: a quick test
    with pytest.raises(ValueError, match="place_cap"):
        esmn_settings({**base, "place_cap": 0})
    assert build_core(build_parts(base), base).detector.place_cap is None
    s = {**base, "place_cap": 2}
    core = build_core(build_parts(s), s)
    assert core.detector.place_cap == 2
    core.reset()
    rng = np.random.default_rng(0)
    frame = torch.rand(1, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    stale: list[int] = []
    for t in range(80):  # back and forth along a 1.2 m corridor: the same few place cells again and again
        d = np.array([0.1 if (t // 12) % 2 == 0 else -0.1, 0.0, 0.0]) + rng.normal(0, 0.005, 3)
        core.step(frame, torch.tensor(d, dtype=torch.float32)[None])
        grid = core.detector._grid
        live = {int(x) for e in grid._cells.values() for x in e[0][e[2]:e[3]]}
        assert set(core.correction.views) == live | set(core.correction._stale)
        stale = core.correction._stale
    assert core.detector.stored < 80 and len(core.correction.views) <= core.detector.stored + len(stale)
