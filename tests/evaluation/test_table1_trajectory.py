"""Table I's trajectory error (online / smoothed / dead reckoning) and its picture (evaluation/table1_trajectory.py)."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest
import torch
from PIL import Image

from esm_lit.evaluation import table1_trajectory as traj
from esm_lit.geometry import compose, integrate
from esm_lit.metrics import absolute_trajectory_error, relative_pose_error


def _route(seed: int, n: int = 200):
    rng = np.random.default_rng(seed)
    d = np.c_[rng.uniform(0, 0.1, n), np.zeros(n), rng.uniform(-0.15, 0.15, n)]
    d[0] = 0
    gt = integrate(d, start=(1.0, 2.0, 0.3))
    return gt, integrate(d * (1 + 0.15 * rng.standard_normal(d.shape)), start=gt[0])


def test_table_rows_are_the_per_route_errors_over_the_first_t_steps():
    tab = traj.TrajectoryTable()
    routes = [_route(s) for s in (0, 1, 2)]
    for gt, est in routes:
        for t in (50, 200):
            tab.add(t, traj.DEAD_RECKONING, gt, est, note="measured egomotion integrated")
            tab.add(t, "ESMN + pose graph (ours)", gt, est, compose([0.5, -0.2, 0.1], gt))  # smoothed: rigid GT
            tab.add(t, "ESMN", gt, est, None, note="smoothed: n/a")
    rows = tab.rows(("ESMN", "ESMN + pose graph (ours)"))
    assert [(r[0], r[1]) for r in rows] == [(t, m) for t in (50, 200)
                                            for m in (traj.DEAD_RECKONING, "ESMN", "ESMN + pose graph (ours)")]
    col = {c: i for i, c in enumerate(traj.COLUMNS)}
    for r in rows:
        t = r[0]
        ate = [absolute_trajectory_error(est[:t], gt[:t]) for gt, est in routes]
        rpe = [relative_pose_error(est[:t], gt[:t]) for gt, est in routes]
        assert r[col["n_episodes"]] == 3 and len(r) == len(traj.COLUMNS)
        assert r[col["ate_online"]] == pytest.approx(np.mean(ate), abs=1e-12) and r[col["ate_online"]] > 0.01
        assert r[col["ate_online_std"]] == pytest.approx(np.std(ate, ddof=1), abs=1e-12)
        assert r[col["rpe_online"]] == pytest.approx(np.mean([v[0] for v in rpe]), abs=1e-12)
        assert r[col["rpe_deg_online"]] == pytest.approx(np.mean([v[1] for v in rpe]), abs=1e-12)
        if r[1] == "ESMN + pose graph (ours)":  # a rigidly moved GT: no error once aligned, none relative
            assert r[col["ate_smoothed"]] < 1e-9 and r[col["rpe_smoothed"]] < 1e-9 and r[col["note"]] == ""
        else:
            assert math.isnan(r[col["ate_smoothed"]]) and r[col["note"]]


def test_figure_draws_one_route_with_its_maps(tmp_path):
    gt, dr = _route(0)
    online = dr.copy()
    online[100:] = gt[100:]  # corrected at step 100
    maps = [(t, np.eye(32), np.full((32, 32), 0.5)) for t in (50, 200)]
    edges, active = np.array([[10, 150], [20, 180], [5, 190]]), np.array([True, False, True])
    png = traj.trajectory_figure(tmp_path, "ESMN + pose graph (ours)", gt, dr, online, gt, edges, active, maps)
    small = traj.trajectory_figure(tmp_path, "ESMN", gt, dr, online, None, np.zeros((0, 2), int), np.zeros(0, bool),
                                   maps[:1], name="one_map")
    big, one = Image.open(png), Image.open(small)
    assert png.name == "table1_trajectory.png" and big.width > big.height
    assert big.width > one.width  # a map column per t
    pixels = np.asarray(big.convert("RGB")).reshape(-1, 3).astype(int)
    # the rejected edge's red (tab:red 214,39,40) and a kept edge's green (tab:green 44,160,44) are drawn
    for colour in ((214, 39, 40), (44, 160, 44)):
        assert (np.abs(pixels - colour).sum(1) < 40).sum() > 10, colour


def test_loop_edges_and_smoothed_poses_read_the_pose_graph():
    from types import SimpleNamespace

    from esm_lit.models.pose_graph import PoseGraph
    from esm_lit.models.view_registration import ViewRegistration
    from esm_lit.runtime.corrections import NoCorrection, PoseGraphCorrection

    g = PoseGraph(every=4)
    g.reset(np.zeros(3))
    for _ in range(40):
        g.add_step([0.1, 0.0, 0.05])
    g.add_loop(2, 30, [0.0, 0.0, 0.0])
    core = SimpleNamespace(correction=PoseGraphCorrection(ViewRegistration(extent=7.68), g))  # the core's part
    pairs, active = traj.loop_edges(core)
    assert pairs.tolist() == [[2, 30]] and active.tolist() == [True]
    np.testing.assert_allclose(traj.smoothed_poses(core), g.poses())
    none = SimpleNamespace(correction=NoCorrection())
    assert traj.smoothed_poses(none) is None and traj.loop_edges(none)[0].shape == (0, 2)


@pytest.mark.slow
def test_table1_writes_the_trajectory_table_and_figure(tmp_path_factory):
    """End to end on a tiny generated dataset, untrained BVU and PU: dead reckoning is the integrated measured
    egomotion of the episode's files, the ESMN without a correction keeps it, the pose graph row has a smoothed
    trajectory, and the figure is written."""
    from tiny_runs import generate_tiny, save_untrained
    from esm_lit.episodes import episode_dirs, read_episode
    from esm_lit.evaluation import table1
    from esm_lit.systems.bvu import BVUPerFrameSystem
    from esm_lit.systems.pu import PlaceUnitSystem

    tmp = tmp_path_factory.mktemp("t1traj")
    ds = generate_tiny(tmp / "tiny", 64, "[maze2_digits,maze6_digits]", 200)
    torch.manual_seed(0)
    bvu = save_untrained(BVUPerFrameSystem(mapper="small"), tmp / "bvu.ckpt")
    pu = save_untrained(PlaceUnitSystem(place_net="small"), tmp / "pu.ckpt")
    out = table1.run(ds, tmp / "t1", bvu, pu_ckpt=pu, t_values=(32, 10 ** 6), memory_size=64, recent_window=40,
                     max_episodes=1, progress=False)
    rows = list(csv.DictReader(open(tmp / "t1" / "table1_trajectory.csv")))
    assert [r[1] for r in out["trajectory_table"]] == [r["model"] for r in rows]
    got = {(int(r["t"]), r["model"]): r for r in rows}
    T = max(t for t, _ in got)
    assert {m for t, m in got if t == T} == {traj.DEAD_RECKONING, "ESMN", "ESMN + registration (ours)",
                                             "ESMN + pose graph (ours)"}
    ep = read_episode(episode_dirs(ds, "test")[0], names=["pose", "delta_measured"])
    gt = np.asarray(ep["pose"], np.float32).astype(np.float64)
    dead = integrate(np.asarray(ep["delta_measured"], np.float32).astype(np.float64), start=gt[0])
    assert len(gt) == T
    for t in (32, T):
        dr = got[(t, traj.DEAD_RECKONING)]
        assert float(dr["ate_online"]) == pytest.approx(absolute_trajectory_error(dead[:t], gt[:t]), abs=1e-9)
        assert float(got[(t, "ESMN")]["ate_online"]) == pytest.approx(float(dr["ate_online"]), abs=1e-9)
        assert "n/a" in got[(t, "ESMN")]["note"] and got[(t, "ESMN")]["ate_smoothed"] == "nan"
        assert math.isfinite(float(got[(t, "ESMN + pose graph (ours)")]["ate_smoothed"]))
    assert (tmp / "t1" / "table1_trajectory.png").is_file() and (tmp / "t1" / "table1_trajectory.md").is_file()
