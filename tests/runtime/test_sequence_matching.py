"""Sequence matching: progress alignment by brute force, online == offline, a look-alike view loses to a route."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from esm_lit.models.pu import pair_distance
from esm_lit.runtime.loop_closure import LoopClosureDetector, best_matches
from esm_lit.runtime.sequence_matching import SequenceSpec, offset_frames, progress, sequence_similarity


def _mse_similarity(q, m):
    return 1.0 / (1.0 + pair_distance(m, q.reshape(1, -1).expand_as(m), "mse"))


def _egomotion(T: int, seed: int = 0) -> np.ndarray:
    """(T, 3) steps like the planner's: forward moves, turns in place and some standing still."""
    rng = np.random.default_rng(seed)
    d = np.zeros((T, 3))
    kind = rng.integers(0, 3, T)
    d[kind == 0, 0] = rng.uniform(0.02, 0.09, (kind == 0).sum())
    d[kind == 1, 2] = rng.uniform(-0.17, 0.17, (kind == 1).sum())
    return d


def test_progress_counts_metres_and_turns():
    d = np.array([[0.0, 0.0, 0.0], [0.03, 0.04, 0.0], [0.0, 0.0, -0.5], [0.06, 0.08, 0.25]])
    assert np.allclose(progress(d, turn_m=2.0), [0.0, 0.05, 1.05, 1.65])


def test_offset_frames_is_the_latest_frame_far_enough_back():
    d = _egomotion(200)
    spec = SequenceSpec(length=7, step_m=0.12, turn_m=0.5)
    p = progress(d, spec.turn_m)
    got = offset_frames(p, np.arange(200), spec)
    for b in range(200):
        for j in range(spec.length):
            ok = [i for i in range(b + 1) if p[i] <= p[b] - j * spec.step_m + 1e-9]
            assert got[j, b] == (max(ok) if ok else 0)
    assert (got[0] == np.arange(200)).all()  # offset 0 is the step itself


def test_sequence_similarity_is_the_mean_along_aligned_frames():
    rng = np.random.default_rng(1)
    T, spec = 60, SequenceSpec(length=5, step_m=0.1, turn_m=1.0)
    sim = rng.uniform(size=(T, T))
    p = progress(_egomotion(T, 1), spec.turn_m)
    idx = offset_frames(p, np.arange(T), spec)
    want = np.array([[np.mean([sim[idx[j, a], idx[j, b]] for j in range(spec.length)]) for b in range(T)]
                     for a in range(T)])
    assert np.allclose(sequence_similarity(sim, p, spec), want)
    assert np.array_equal(sequence_similarity(sim, p, SequenceSpec(length=1)), sim)


def test_online_sequence_detector_equals_offline_scores():
    rng = np.random.default_rng(2)
    T = 180
    d = _egomotion(T, 2)
    xy = np.cumsum(rng.normal(scale=0.05, size=(T, 2)), 0)
    desc = torch.from_numpy(rng.normal(size=(T, 16))).float()
    spec = SequenceSpec(length=6, step_m=0.1, turn_m=0.8)
    det = LoopClosureDetector(_mse_similarity, radius_m=0.6, recent_window=40, alpha=2.0, sequence=spec)
    online = []
    for t in range(T):
        online.append(det.query(desc[t], xy[t], d[t]))
        det.add(desc[t], xy[t], d[t])
    sim = np.stack([_mse_similarity(desc[b], desc).numpy() for b in range(T)], 1)
    s, m = best_matches(sequence_similarity(sim, progress(d, spec.turn_m), spec), xy, 0.6, 40)
    assert np.allclose([o[0] for o in online], s, atol=1e-6)
    assert [o[1] for o in online] == m.tolist()


def test_a_look_alike_view_beats_the_route_alone_but_not_in_sequence():
    """A loop over 60 places, then again to place 29; a view identical to the query sits at a wrong place.
    Single views: the look-alike wins. Sequences of 8 views: the route's own start wins."""
    rng = np.random.default_rng(3)
    places = rng.normal(size=(60, 16))
    route = np.r_[places, places[:30]]  # out over places 0..59, then round the loop again to place 29
    desc = torch.from_numpy(route + rng.normal(scale=0.3, size=route.shape)).float()
    T = len(route)
    query = T - 1  # back at place 29
    decoy = 45
    desc[decoy] = desc[query]  # a wrong place that looks exactly like the query view
    d = np.tile([0.1, 0.0, 0.0], (T, 1))
    xy = np.zeros((T, 2))  # the closeness gate admits everything; recency excludes the last 20
    sim = np.stack([_mse_similarity(desc[b], desc).numpy() for b in range(T)], 1)
    _, m1 = best_matches(sim, xy, None, 20)
    spec = SequenceSpec(length=8, step_m=0.1, turn_m=0.0)
    _, m8 = best_matches(sequence_similarity(sim, progress(d, 0.0), spec), xy, None, 20)
    assert m1[query] == decoy
    assert m8[query] == 29


def test_bad_specs_and_a_missing_egomotion_are_refused():
    for bad in ({"length": 0}, {"length": 2.5}, {"step_m": 0.0}, {"turn_m": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            SequenceSpec(**bad)
    det = LoopClosureDetector(_mse_similarity, radius_m=None, recent_window=1, sequence=SequenceSpec(length=3))
    with pytest.raises(ValueError, match="egomotion"):
        det.add(torch.zeros(4), np.zeros(2))
