"""The long-stream figures of ``esm-lit bench inference`` (bench/long_stream.py) at a tiny length: present and sane
(no timing is asserted), and the route's frames follow its true places."""
from __future__ import annotations

import math

import numpy as np
import pytest

from esm_lit.bench import long_stream

#: the figures the issue names, without the ``long_`` prefix
NAMED = ("steps_per_s", "step_time_ratio", "rss_growth_mb", "rss_mb_per_explored_m2", "pose_graph_ms_per_step")


def _check(fig: dict[str, float], n: int, prefix: str = "") -> None:
    for name in NAMED:
        assert prefix + name in fig, name
    assert fig[prefix + "steps"] == n and 0 < fig[prefix + "stored_places"] <= n
    assert fig[prefix + "views_held"] <= fig[prefix + "stored_places"] + 1
    assert fig[prefix + "steps_per_s"] > 0 and fig[prefix + "explored_m2"] > 0
    assert math.isfinite(fig[prefix + "step_time_ratio"]) and fig[prefix + "step_time_ratio"] > 0
    assert math.isfinite(fig[prefix + "rss_growth_mb"]) and math.isfinite(fig[prefix + "rss_mb_per_explored_m2"])
    assert fig[prefix + "pose_graph_ms_per_step"] > 0  # the pose graph ran (its odometry steps at least)
    assert fig[prefix + "correction_ms_per_step"] >= fig[prefix + "redraw_ms_per_step"] >= 0
    # the memory cannot have written more than the stream's windows cover: N x N cells of 0.24 m per step
    assert fig[prefix + "explored_m2"] <= n * (32 * 0.24) ** 2


def test_long_stream_figures_are_present_and_sane():
    _check(long_stream.measure(200), 200)


@pytest.mark.slow
def test_long_stream_figures_in_a_fresh_process():
    fig = long_stream.figures(300)
    _check(fig, 300, prefix="long_")


def test_route_revisits_show_the_same_view_at_the_same_place():
    r = long_stream.route(1500, seed=0)
    T = len(r["pose"])
    assert r["measured"].shape == r["delta"].shape == (T, 3) and r["view"].shape == (T,)
    noisy = np.abs(r["measured"][1:] - r["delta"][1:])
    assert noisy.max() > 0 and np.allclose(r["measured"][0], 0)
    # one frame per visited place: the steps that show a view lie within one place cell and heading bin of each other
    cell, bins = long_stream.PLACE_CELL_M, long_stream.HEADING_BINS
    for v in np.unique(r["view"])[:50]:
        steps = np.flatnonzero(r["view"] == v)
        xy = r["pose"][steps, :2]
        assert np.ptp(xy, axis=0).max() < cell + 1e-9
        h = np.mod(r["pose"][steps, 2], 2 * np.pi)
        assert np.ptp(np.floor(h / (2 * np.pi / bins))) == 0
    assert len(r["frames"]) < T  # the route returns to places it saw: fewer views than steps
