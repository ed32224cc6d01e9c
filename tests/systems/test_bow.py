"""BoW baseline options against independent oracles: dense grid, RootSIFT, opponent colour, tf-idf, pyramid."""
from __future__ import annotations

import inspect
import json
import math

import cv2
import numpy as np
import pytest
from scipy.spatial.distance import cdist

from esm_lit.baselines.place_describers import (BoWDescriber, BoWVocabulary, SiftOptions, bow_histogram,
                                              dense_keypoints, inverse_document_frequency, opponent_channels,
                                              pyramid_weights, sift_descriptors, sift_features)


def _frames(n: int, seed: int = 0, size: int = 64) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        img = np.ascontiguousarray(np.full((size, size, 3), 128, np.uint8))
        for _ in range(12):
            c = tuple(int(v) for v in rng.integers(0, 255, 3))
            x, y = rng.integers(4, size - 4, 2)
            cv2.circle(img, (int(x), int(y)), int(rng.integers(2, 8)), c, -1)
        out.append(img)
    return np.stack(out)


def test_dense_keypoints_lie_on_the_grid_at_every_scale():
    kps = dense_keypoints(128, 16, (8.0, 24.0))
    centres = [8 + 16 * i for i in range(8)]  # written out: 8, 24, ..., 120
    want = sorted((float(x), float(y), s) for x in centres for y in centres for s in (8.0, 24.0))
    assert sorted((k.pt[0], k.pt[1], k.size) for k in kps) == want
    d, xy = sift_features(_frames(1)[0], SiftOptions(128, "dense", 16, (8, 24)))
    assert d.shape == (128, 128) and xy.shape == (128, 2)
    np.testing.assert_allclose(sorted(map(tuple, xy * 128)), sorted((x, y) for x, y, _ in want))


def test_dense_default_is_the_original_baseline():
    """keypoints=dense, one scale = the pitch: what fig6 computed before the options (cv2 directly)."""
    f = _frames(1, seed=3)[0]
    g = cv2.resize(cv2.cvtColor(f, cv2.COLOR_RGB2GRAY), (128, 128), interpolation=cv2.INTER_LINEAR)
    kps = [cv2.KeyPoint(float(x), float(y), 16.0) for y in range(8, 128, 16) for x in range(8, 128, 16)]
    _, want = cv2.SIFT_create().compute(g, kps)
    np.testing.assert_array_equal(sift_features(f, SiftOptions(128, "dense", 16))[0], want)
    np.testing.assert_array_equal(sift_descriptors(f, 128, 16), want)


def test_both_keypoints_are_detected_plus_grid_and_upsampling_finds_more():
    f = _frames(1, seed=4)[0]
    n_det = sift_features(f, SiftOptions(128, "detect"))[0].shape[0]
    n_both = sift_features(f, SiftOptions(128, "both", 32))[0].shape[0]
    assert n_det > 0 and n_both == n_det + 16
    assert sift_features(f, SiftOptions(256, "detect"))[0].shape[0] > sift_features(f, SiftOptions(64, "detect"))[0].shape[0]


def test_rootsift_is_sqrt_of_l1_normalised_sift():
    f = _frames(1, seed=5)[0]
    for color in ("grey", "opponent"):
        raw = sift_features(f, SiftOptions(128, "dense", 32, color=color))[0].astype(np.float64)
        root = sift_features(f, SiftOptions(128, "dense", 32, color=color, rootsift=True))[0]
        for b in range(raw.shape[1] // 128):
            blk = raw[:, 128 * b:128 * (b + 1)]
            np.testing.assert_allclose(root[:, 128 * b:128 * (b + 1)], np.sqrt(blk / blk.sum(1, keepdims=True)),
                                       rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose((root ** 2).sum(1), raw.shape[1] // 128, rtol=1e-5)  # unit L2 per block


def test_opponent_sift_is_sift_of_each_opponent_channel():
    f = _frames(1, seed=6)[0]
    r, g, b = (float(v) for v in f[10, 20])
    o1, o2, o3 = (c[10, 20] for c in opponent_channels(f))
    assert (o1, o2, o3) == (round((r - g) / 2 + 128), round((r + g - 2 * b) / 4 + 128), round((r + g + b) / 3))
    d = sift_features(f, SiftOptions(128, "dense", 16, color="opponent"))[0]
    assert d.shape == (64, 384)
    kps = dense_keypoints(128, 16, (16.0,))
    sift = cv2.SIFT_create()
    for i, c in enumerate(opponent_channels(f)):
        _, want = sift.compute(cv2.resize(c, (128, 128), interpolation=cv2.INTER_LINEAR), kps)
        np.testing.assert_array_equal(d[:, 128 * i:128 * (i + 1)], want)


def test_tfidf_histogram_by_hand():
    idf = np.array([1.0, 2.0, 3.0, 0.5], np.float32)
    words, xy = np.array([0, 0, 1, 3]), np.full((4, 2), 0.5, np.float32)
    raw = np.array([2 / 4 * 1.0, 1 / 4 * 2.0, 0.0, 1 / 4 * 0.5])
    np.testing.assert_allclose(bow_histogram(words, xy, idf, "tfidf"), raw / np.linalg.norm(raw), rtol=1e-6)
    tf = np.array([2, 1, 0, 1]) / 4
    np.testing.assert_allclose(bow_histogram(words, xy, idf, "tf"), tf / np.linalg.norm(tf), rtol=1e-6)
    sq = np.sqrt(tf) * idf
    np.testing.assert_allclose(bow_histogram(words, xy, idf, "tfidf", power=0.5), sq / np.linalg.norm(sq), rtol=1e-6)
    assert not bow_histogram(np.zeros(0, np.int64), np.zeros((0, 2)), idf).any()
    np.testing.assert_allclose(inverse_document_frequency(np.array([4, 1, 0]), 4),
                               [1.0, math.log(5 / 2) + 1, math.log(5) + 1], rtol=1e-6)


def test_fit_idf_counts_the_frames_holding_each_word():
    frames = _frames(8, seed=7)
    sift = SiftOptions(128, "dense", 16)
    vocab = BoWVocabulary.fit(frames, k=12, seed=0, sift=sift)
    df = np.zeros(12)
    for f in frames:  # nearest centre by brute force (scipy), not the vocabulary's own assign
        d = sift_features(f, sift)[0]
        df[np.unique(cdist(d, vocab.centres, "sqeuclidean").argmin(1))] += 1
    np.testing.assert_allclose(vocab.idf, np.log(9 / (1 + df)) + 1, rtol=1e-5)


def test_spatial_pyramid_by_hand():
    pw = pyramid_weights(2)
    np.testing.assert_allclose(pw, [0.25, 0.25, 0.5])  # Lazebnik et al.: 1/4, 1/4, 1/2 for L = 2
    idf = np.array([1.0, 2.0], np.float32)
    words = np.array([0, 1, 1])
    xy = np.array([[0.1, 0.1], [0.9, 0.2], [0.8, 0.7]], np.float32)  # cells (y, x): (0, 0), (0, 1), (1, 1)
    w1 = pyramid_weights(1)  # [1/2, 1/2]
    lvl0 = w1[0] * np.array([1 / 3 * 1, 2 / 3 * 2])
    lvl1 = w1[1] * np.array([1 / 3, 0, 0, 1 / 3 * 2, 0, 0, 0, 1 / 3 * 2])  # cell-major, words within a cell
    want = np.r_[lvl0, lvl1]
    np.testing.assert_allclose(bow_histogram(words, xy, idf, "tfidf", pyramid=1), want / np.linalg.norm(want),
                               rtol=1e-6)
    assert bow_histogram(words, xy, idf, pyramid=2).shape == (2 * (1 + 4 + 16),)


def test_new_options_round_trip_and_describe(tmp_path):
    frames = _frames(10, seed=8)
    sift = SiftOptions(96, "both", 12, (12, 24), rootsift=True, color="opponent")
    vocab = BoWVocabulary.fit(frames, k=16, seed=0, sift=sift)
    loaded = BoWVocabulary.load(vocab.save(tmp_path / "v.npz"))
    assert loaded.sift == sift and loaded.centres.shape == (16, 384)
    np.testing.assert_array_equal(loaded.idf, vocab.idf)
    bow = BoWDescriber(loaded, "tfidf", pyramid=1, power=0.5)
    desc = bow.describe(frames[:3])
    assert desc.shape == (3, 16 * 5)
    np.testing.assert_allclose(desc.norm(dim=1).numpy(), 1.0, rtol=1e-5)
    np.testing.assert_array_equal(desc[0].numpy(), vocab.histogram(frames[0], "tfidf", 1, 0.5))


def test_format_1_vocabulary_still_loads(tmp_path):
    centres, idf = np.random.default_rng(0).random((8, 128)).astype(np.float32), np.ones(8, np.float32)
    settings = json.dumps({"sift_size": 128, "dense_step": 16, "format": 1}).encode()
    with open(tmp_path / "old.npz", "wb") as f:
        np.savez(f, centres=centres, idf=idf, settings=np.frombuffer(settings, np.uint8))
    v = BoWVocabulary.load(tmp_path / "old.npz")
    assert v.sift == SiftOptions(128, "dense", 16)
    np.testing.assert_array_equal(v.centres, centres)


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="keypoints"):
        SiftOptions(keypoints="grid")
    with pytest.raises(ValueError, match="color"):
        SiftOptions(color="rgb")
    vocab = BoWVocabulary(np.zeros((4, 128)), np.ones(4))
    with pytest.raises(ValueError, match="weighting"):
        BoWDescriber(vocab, weighting="bm25")
    with pytest.raises(ValueError, match="power"):
        BoWDescriber(vocab, power=2.0)


def test_fig6_refuses_a_cached_vocabulary_of_other_settings(tmp_path):
    from esm_lit.evaluation.fig6 import bow_vocabulary

    path = BoWVocabulary.fit(_frames(6), k=8, seed=0, sift=SiftOptions(128, "dense", 16)).save(tmp_path / "v.npz")
    assert bow_vocabulary(tmp_path, "train", 8, path, sift=SiftOptions(128, "dense", 16)).size == 8
    with pytest.raises(ValueError, match="rootsift"):
        bow_vocabulary(tmp_path, "train", 8, path, sift=SiftOptions(128, "dense", 16, rootsift=True))
    with pytest.raises(ValueError, match="words"):
        bow_vocabulary(tmp_path, "train", 16, path, sift=SiftOptions(128, "dense", 16))


def test_fig6_bow_keys_are_checked_before_any_work(tmp_path):
    from esm_lit.evaluation import fig6
    from esm_lit.evaluation.cli import parse_kwargs

    kwargs, _ = parse_kwargs("fig6", [f"root={tmp_path}", f"out_dir={tmp_path / 'o'}", "bow_dense_scales=[4,8]",
                                      "bow_words=512", "bow_power=0.5"])
    assert kwargs["bow_dense_scales"] == (4, 8) and kwargs["bow_words"] == 512
    with pytest.raises(ValueError, match="keypoints"):
        fig6.run(tmp_path, tmp_path / "o", bow_keypoints="grid")  # no episodes there: raised before reading
    with pytest.raises(ValueError, match="power"):
        fig6.run(tmp_path, tmp_path / "o", bow_power=2.0)
    d = {k: v.default for k, v in inspect.signature(fig6.run).parameters.items()}
    assert fig6.SIFT_DEFAULT == SiftOptions(d["bow_sift_size"], d["bow_keypoints"], d["bow_dense_step"],
                                            d["bow_dense_scales"], d["bow_rootsift"], d["bow_color"])
