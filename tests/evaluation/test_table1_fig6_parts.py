"""Figure 6 labels (the recalled frame must be the same place) and Table I's resampling of baseline maps."""
from __future__ import annotations

import numpy as np
import torch

from esm_lit.evaluation.fig6 import frame_labels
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
    assert MODEL_ORDER == ("3D-CNN", "LSTM Direct", "HDU+BVU", "HDU+BVU+PU+GU")
