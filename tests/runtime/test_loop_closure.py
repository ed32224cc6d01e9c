"""Loop-closure detector: masks, the return to the start of a loop, online == offline, the baselines."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.distance import cdist

from esm_lit.models.pu import pair_distance
from esm_lit.runtime.loop_closure import LoopClosureDetector, admissible_mask, best_matches
from esm_lit.baselines.place_describers import (BoWDescriber, BoWVocabulary, ChanceDescriber, PixelwiseDescriber,
                                              similarity_matrix)


def _position_features(xy: np.ndarray, dim: int = 64, seed: int = 0) -> torch.Tensor:
    """Random Fourier features of positions: descriptors whose distance grows with metric distance."""
    rng = np.random.default_rng(seed)
    w = rng.normal(scale=0.8, size=(2, dim))
    b = rng.uniform(0, 2 * np.pi, dim)
    return torch.from_numpy(np.cos(xy @ w + b)).float()


def _mse_similarity(q, m):
    return 1.0 / (1.0 + pair_distance(m, q.reshape(1, -1).expand_as(m), "mse"))


def _circle(T: int = 240, r: float = 3.0, laps: float = 1.15) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi * laps, T)
    return np.stack([r * np.cos(a), r * np.sin(a)], 1)


def test_detector_finds_the_return_to_the_start():
    xy = _circle()
    desc = _position_features(xy)
    det = LoopClosureDetector(_mse_similarity, radius_m=1.0, recent_window=80, alpha=0.8)
    matches = [m for t in range(len(xy)) if (m := det.step(desc[t], xy[t])) is not None]
    assert matches, "no loop closure found on a trajectory that returns to its start"
    T = len(xy)
    steps_per_lap = T / 1.15
    for m in matches:
        assert m.step >= steps_per_lap - 20  # only after coming back
        assert m.match < 0.2 * T  # recognised the start of the loop
        # oracle: the match is the nearest admissible earlier position (features are position-monotone here)
        cand = np.arange(0, m.step - 80 + 1)
        near = cand[np.linalg.norm(xy[cand] - xy[m.step], axis=1) < 1.0]
        nearest = near[np.argmin(cdist(xy[near], xy[m.step:m.step + 1]).ravel())]
        assert np.linalg.norm(xy[m.match] - xy[nearest]) < 0.15


def test_recency_mask_excludes_recent_steps_even_when_identical():
    T = 100
    desc = torch.ones(T, 8)  # every view identical: only the masks decide
    xy = np.zeros((T, 2))
    det = LoopClosureDetector(_mse_similarity, radius_m=None, recent_window=30, alpha=0.5)
    out = [det.step(desc[t], xy[t]) for t in range(T)]
    assert all(o is None for o in out[:30])
    assert all(o is not None and o.match <= o.step - 30 for o in out[30:])


def test_closeness_mask_excludes_far_places_even_when_identical():
    T = 60
    desc = torch.ones(T, 8)
    xy = np.zeros((T, 2))
    xy[:20, 0] = 10.0  # the first 20 steps are 10 m away
    mask = admissible_mask(59, torch.from_numpy(xy[:59]), torch.zeros(2, dtype=torch.float64), 3.0, 5)
    assert not mask[:20].any() and mask[20:55].all() and not mask[55:].any()
    det = LoopClosureDetector(_mse_similarity, radius_m=3.0, recent_window=5, alpha=0.5)
    for t in range(T):
        m = det.step(desc[t], xy[t])
        if m is not None and t >= 20:
            assert m.match >= 20  # from the origin, the identical views 10 m away never match
    det2 = LoopClosureDetector(_mse_similarity, radius_m=3.0, recent_window=50, alpha=0.5)
    assert all(det2.step(desc[t], xy[t]) is None for t in range(50))


def test_online_detector_equals_offline_scores():
    xy = _circle(T=180)
    desc = _position_features(xy, seed=3)
    sim = 1.0 / (1.0 + torch.cdist(desc.double(), desc.double()) ** 2 / desc.shape[1])
    scores, matches = best_matches(sim.numpy(), xy, radius_m=2.0, recent_window=40)
    det = LoopClosureDetector(_mse_similarity, radius_m=2.0, recent_window=40, alpha=0.0)
    for t in range(len(xy)):
        s, m = det.query(desc[t], xy[t])
        det.add(desc[t], xy[t])
        assert m == matches[t]
        assert s == pytest.approx(scores[t], abs=1e-5)
    # brute-force oracle for the offline form
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    for b in range(0, len(xy), 17):
        ok = [a for a in range(b - 40 + 1) if d[a, b] < 2.0]
        assert scores[b] == pytest.approx(max((sim[a, b].item() for a in ok), default=0.0), abs=1e-9)


def test_detector_rejects_bad_settings():
    with pytest.raises(ValueError, match="recent_window"):
        LoopClosureDetector(_mse_similarity, recent_window=0)
    with pytest.raises(ValueError, match="radius_m"):
        LoopClosureDetector(_mse_similarity, radius_m=-1.0)


def _textured_frames(n: int, seed: int = 0, size: int = 64) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        img = np.full((size, size, 3), 128, np.uint8)
        for _ in range(12):
            c = tuple(int(v) for v in rng.integers(0, 255, 3))
            x, y = rng.integers(4, size - 4, 2)
            img = np.ascontiguousarray(img)
            import cv2
            cv2.circle(img, (int(x), int(y)), int(rng.integers(2, 8)), c, -1)
        out.append(img)
    return np.stack(out)


def test_bow_vocabulary_round_trip(tmp_path):
    frames = _textured_frames(12)
    vocab = BoWVocabulary.fit(frames, k=16, seed=0)
    path = vocab.save(tmp_path / "vocab.npz")
    loaded = BoWVocabulary.load(path)
    np.testing.assert_array_equal(loaded.centres, vocab.centres)
    np.testing.assert_array_equal(loaded.idf, vocab.idf)
    for f in frames[:4]:
        np.testing.assert_array_equal(loaded.histogram(f), vocab.histogram(f))
    h = vocab.histogram(frames[0])
    assert h.shape == (16,) and np.linalg.norm(h) == pytest.approx(1.0, abs=1e-5)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a vocabulary")
    with pytest.raises(ValueError, match="bad.npz"):
        BoWVocabulary.load(bad)
    with pytest.raises(ValueError, match="missing.npz"):
        BoWVocabulary.load(tmp_path / "missing.npz")


def test_bow_and_pixelwise_prefer_the_same_view():
    frames = _textured_frames(6, seed=1)
    vocab = BoWVocabulary.fit(_textured_frames(10, seed=2), k=16, seed=0)
    for describer in (BoWDescriber(vocab), PixelwiseDescriber(16)):
        desc = describer.describe(frames)
        sim = similarity_matrix(describer, desc)
        assert sim.shape == (6, 6)
        assert (sim >= 0).all() and (sim <= 1 + 1e-6).all()
        np.testing.assert_allclose(np.diag(sim), 1.0, atol=1e-5)
        off = sim[~np.eye(6, dtype=bool)]
        assert off.max() < 1.0 - 1e-3


def test_chance_is_uniform_and_seeded():
    a = ChanceDescriber(seed=4).similarity(torch.zeros(1), torch.zeros(5000, 1))
    b = ChanceDescriber(seed=4).similarity(torch.zeros(1), torch.zeros(5000, 1))
    assert torch.equal(a, b)
    assert abs(float(a.mean()) - 0.5) < 0.02 and math.isclose(float(a.min()), 0.0, abs_tol=0.01)
