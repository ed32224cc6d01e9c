"""Figure 6 labels (the recalled frame must be the same place), the authors' matrices and every-frame pooling, and
Table I's resampling of baseline maps."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.distance import cdist

from esm_lit.evaluation import fig6
from esm_lit.evaluation.fig6 import authors_matrix, frame_labels, pooled_metrics
from esm_lit.baselines.place_describers import ChanceDescriber, PixelwiseDescriber, PlaceUnitDescriber, similarity_matrix
from esm_lit.evaluation.table1 import MODEL_ORDER, resample_centred
from esm_lit.metrics.loop_closure_scores import loop_closure_labels


def test_match_labels_need_the_recalled_frame_within_the_label_radius():
    # an out-and-back corridor: x = 0..4 then back to 0 (steps of 0.5 m)
    x = np.r_[np.arange(0, 4.5, 0.5), np.arange(3.5, -0.5, -0.5)]
    pose = np.stack([x, np.zeros_like(x), np.zeros_like(x)], 1)
    place = loop_closure_labels(torch.from_numpy(pose), recent_window=4, radius=1.0).numpy()
    # frame 12 (x=2.0) truly revisits frame 4 (x=2.0): recalling 4 is right, recalling 0 (x=0, 2 m away) wrong
    m = np.full(len(x), -1)
    m[12], m[13] = 4, 0
    y = frame_labels(pose, m, place, 1.0, "match")
    assert y[12] and not y[13] and not y[0]
    assert np.array_equal(frame_labels(pose, m, place, 1.0, "place"), place)
    assert place[12] and place[13] and not place[:5].any()


def test_resample_centred_scales_about_the_agent():
    g = torch.zeros(1, 8, 8)
    g[0, 1:7, 1:7] = 1.0  # all but a 1 m border of an 8 m window
    same = resample_centred(g, 8.0, 8, 8.0)
    assert torch.allclose(same, g, atol=1e-6)
    half = resample_centred(g, 8.0, 8, 4.0)  # the central 4 m (inside the border), enlarged: all free
    assert torch.allclose(half, torch.ones(1, 8, 8), atol=1e-6)
    wide = resample_centred(g, 8.0, 16, 16.0)  # 16 m view: the 8 m source in the middle, zeros outside
    assert float(wide[0, :4].abs().max()) == 0.0 and torch.allclose(wide[0, 4:12, 4:12], g[0], atol=1e-6)
    assert MODEL_ORDER == ("3D-CNN", "LSTM Direct", "HDU+BVU", "ESMN")


def test_authors_matrices_are_embedding_and_pixel_distances():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, size=(6, 16, 16, 3), dtype=np.uint8)
    net = torch.nn.Sequential(torch.nn.Flatten(), torch.nn.Linear(3 * 16 * 16, 8))
    pu = PlaceUnitDescriber(net, image_size=16, distance="l1")
    z = pu.describe(frames)
    d, kind = authors_matrix(pu, z, similarity_matrix(pu, z))
    assert kind == "distance"
    np.testing.assert_allclose(d, cdist(z.numpy(), z.numpy(), "cityblock"), rtol=1e-5, atol=1e-5)  # L1: a sum
    px = PixelwiseDescriber(8)
    g = px.describe(frames)
    d, kind = authors_matrix(px, g, similarity_matrix(px, g))
    np.testing.assert_allclose(d, cdist(g.numpy(), g.numpy(), "cityblock") / g.shape[1], atol=1e-6)
    ch = ChanceDescriber(0)
    sim = similarity_matrix(ch, ch.describe(frames))
    got, kind = authors_matrix(ch, None, sim)
    assert kind == "similarity" and got is sim


def test_every_frame_pooling_keeps_the_frames_without_a_candidate():
    s = [np.array([0.0, 0.9, 0.2]), np.array([0.7, 0.0])]
    m = [np.array([-1, 3, 0]), np.array([1, -1])]
    y = [np.array([True, True, False]), np.array([False, True])]
    _, s_g, y_g = pooled_metrics(s, m, y)
    assert s_g.tolist() == [0.9, 0.2, 0.7] and y_g.tolist() == [True, False, False]
    _, s_a, y_a = pooled_metrics(s, m, y, every_frame=True)
    assert s_a.size == 5 and y_a.sum() == 3


def test_fig6_refuses_an_unknown_protocol_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="protocol='paper'"):
        fig6.run(tmp_path, tmp_path / "o", protocol="paper")  # no episodes there: raised before reading
