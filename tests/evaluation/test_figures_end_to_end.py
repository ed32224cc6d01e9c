"""End to end on a tiny generated dataset: Figure 5, Figure 6 and Table I write their tables and figures."""
from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest
import torch

from esm_lit.cli import main as cli
from tiny_runs import generate_tiny, save_untrained
from esm_lit.episodes import read_episode


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return generate_tiny(tmp_path_factory.mktemp("ds") / "tiny", 64, "[maze2_digits,maze6_digits]", 200)


@pytest.mark.slow
def test_fig5_fig6_table1(dataset, tmp_path, capsys):
    from esm_lit.evaluation import fig5, fig6, table1
    from esm_lit.systems.bvu import BVUPerFrameSystem
    from esm_lit.systems.pu import PlaceUnitSystem

    torch.manual_seed(0)
    bvu = save_untrained(BVUPerFrameSystem(mapper="small"), tmp_path / "bvu.ckpt")
    bic = save_untrained(BVUPerFrameSystem(mapper="biclassi"), tmp_path / "bic.ckpt")
    pu = save_untrained(PlaceUnitSystem(place_net="small"), tmp_path / "pu.ckpt")
    out5 = fig5.run(dataset, tmp_path / "f5", {"BVU": bvu, "BiClassi": bic, "Chance": "chance"})
    assert {r[1] for r in out5["table"]} == {"BVU", "BiClassi", "Chance"}
    chance = [r for r in out5["table"] if r[1] == "Chance" and r[2] == 32][0]
    assert abs(chance[4] - 1 / 3) < 0.05  # uniform maps vs a mostly-empty GT: MSE of U(0,1) ~ 1/3 (paper .321)
    for f in ("fig5_maze.png", "fig5_table.csv", "fig5_table.md", "fig5_curves.csv"):
        assert (tmp_path / "f5" / f).is_file()
    # the command line runs the same evaluation: conf/evaluate/fig5.yaml composed with key=value overrides
    assert cli(["evaluate", "fig5", f"root={dataset}", f"out_dir={tmp_path / 'f5cli'}", f"models.BVU={bvu}",
                "logger=none"]) == 0
    res = json.loads((tmp_path / "f5cli" / "result.json").read_text())
    bvu_rows = [r for r in out5["table"] if r[1] == "BVU"]
    assert len(res["table"]) == len(bvu_rows) and res["status"] == "ok"
    for got, want in zip(res["table"], bvu_rows):
        assert got == [pytest.approx(float(v)) if isinstance(v, float) or hasattr(v, "dtype") else v
                       for v in want]
    capsys.readouterr()
    out6 = fig6.run(dataset, tmp_path / "f6", pu_ckpt=pu, recent_window=40, bow_words=32,
                    vocab_path=tmp_path / "f6" / "vocab.npz")
    err = capsys.readouterr().err  # progress: one plain line per method and episode (stderr is not a terminal)
    n_ep = len(fig6.digit_episodes(dataset, "test"))
    for m in ("PU", "BoW", "pixelwise", "chance"):
        for e in range(1, n_ep + 1):
            assert re.search(rf"^fig6: {m} {e}/{n_ep} episodes, \d+ frames, \d+ s$", err, re.M), (m, e, err)
    assert "fig6: BoW vocabulary: 32 words learned" in err and re.search(r"^fig6: done, 8 rows", err, re.M)
    assert "\r" not in err and "\x1b" not in err
    methods = ["PU", "BoW", "pixelwise", "chance"]
    assert [r[0] for r in out6["table"]] == methods + [m + " + sequence" for m in methods]
    assert [r[1] for r in out6["table"]] == ["view"] * 4 + ["sequence 20 x 0.15 m"] * 4
    for name in ("vocab.npz", "fig6c_pr.png", "fig6a_examples.png", "fig6a_examples_sequence.png"):
        assert (tmp_path / "f6" / name).is_file(), name
    rows = list(csv.DictReader(open(tmp_path / "f6" / "fig6_table.csv")))
    assert all(0.0 <= float(r["average_precision"]) <= 1.0 for r in rows)
    # both label conventions, Recall@k beside AP, and the pose-oracle ceiling
    col = {c: i for i, c in enumerate(out6["columns"])}
    assert [r[0] for r in out6["view_overlap_table"]] == [r[0] for r in out6["table"]]
    for hf, vo in zip(out6["table"], out6["view_overlap_table"]):
        assert vo[col["n_with_match"]] <= hf[col["n_with_match"]] and vo[col["n_frames"]] == hf[col["n_frames"]]
        assert 0.0 <= hf[col["recall@1"]] <= hf[col["recall@5"]] <= 1.0
    for r in (out6["table"][0], out6["view_overlap_table"][0]):  # PU: Recall@1 counts the correct best matches
        assert r[col["recall@1"]] * r[col["n_with_match"]] == pytest.approx(r[col["n_positive"]])
    oracle0 = [r for r in out6["ceiling_table"] if r[:2] == ["heading_free", "pose oracle c=0"]][0]
    assert oracle0[1 + col["recall@1"]] == 1.0 and oracle0[1 + col["average_precision"]] == 1.0
    assert {"view_overlap/pu/recall@1", "heading_free/bow/average_precision", "view_overlap/chance/recall@5",
            "heading_free/ceiling/view_based_recall"} <= set(out6["metrics"])
    for name in ("fig6_view_overlap_table.md", "fig6_ceiling.md"):
        assert (tmp_path / "f6" / name).is_file(), name
    assert cli(["evaluate", "fig6", f"root={dataset}", f"out_dir={tmp_path / 'f6cli'}", "methods=[chance]",
                "sequence_length=1", "recent_window=40", "logger=none"]) == 0
    res6 = json.loads((tmp_path / "f6cli" / "result.json").read_text())
    assert [r[0] for r in res6["view_overlap_table"]] == ["chance"] and res6["ceiling_columns"][0] == "labels"
    assert set(res6["metrics"]) == {f"{c}/chance/{m}" for c in ("heading_free", "view_overlap") for m in
                                    ("average_precision", "precision_at_full_recall", "recall@1", "recall@5")} | {
        "heading_free/ceiling/view_based_recall"}
    auth = fig6.run(dataset, tmp_path / "f6a", pu_ckpt=pu, recent_window=40, bow_words=32, sequence_length=1,
                    vocab_path=tmp_path / "f6" / "vocab.npz", protocol="authors")
    n_all = sum(len(read_episode(d, names=["pose"])["pose"]) for d in fig6.digit_episodes(dataset, "test"))
    assert [r[0] for r in auth["table"]] == methods and {r[-3] for r in auth["table"]} == {n_all}  # every frame
    assert len({r[-2] for r in auth["table"]}) == 1  # method-independent labels
    from esm_lit.systems.global_baselines import CNN3DDirectSystem, LSTMDirectSystem

    lstm = save_untrained(LSTMDirectSystem(mapper="small", hidden=32, out_size=16, global_extent=15.36), tmp_path / "l.ckpt")
    cnn3d = save_untrained(CNN3DDirectSystem(n_frames=4, out_size=16, global_extent=15.36), tmp_path / "c.ckpt")  # cap 46
    capsys.readouterr()
    out1 = table1.run(dataset, tmp_path / "t1", bvu, pu_ckpt=pu, lstm_ckpt=lstm, cnn3d_ckpt=cnn3d,
                      t_values=(32, 64), memory_size=64, recent_window=40, max_episodes=1)
    err = capsys.readouterr().err
    for m in ("3D-CNN", "LSTM Direct", "HDU+BVU", "ESMN", "HDU+BVU, true egomotion (ours)"):
        assert re.search(rf"^table1: {re.escape(m)} 1/1 episodes, \d+ steps, \d+ s$", err, re.M), (m, err)
    assert "\r" not in err and "\x1b" not in err
    quiet = table1.run(dataset, tmp_path / "t1q", bvu, t_values=(32,), memory_size=64, max_episodes=1,
                       progress=False)
    assert [r[1] for r in quiet["table"]] == ["HDU+BVU", "HDU+BVU, true egomotion (ours)"]
    assert "table1:" not in capsys.readouterr().err
    assert [(r[0], r[1]) for r in out1["table"]] == [
        (t, m) for t in (32, 64) for m in ("3D-CNN", "LSTM Direct", "HDU+BVU", "ESMN",
                                            "ESMN + registration (ours)", "ESMN + pose graph (ours)",
                                            "HDU+BVU, true egomotion (ours)")]
    capped = [r for r in out1["table"] if r[1] == "3D-CNN"]
    assert capped[0][2] == 1 and capped[1][2] == 0 and "t > model's capacity (46 steps)" in capped[1][-1]
    assert all(0.0 <= r[3] for r in out1["table"] if r[2])
    assert (tmp_path / "t1" / "fig6b_global_maps.png").is_file()
    for r in out1["table"]:  # the per-route rows average to the table's (the spread pools them over routes)
        routes = [p[3:] for p in out1["per_route_table"] if (p[0], p[1]) == (r[0], r[1])]
        assert len(routes) == r[2]
        assert not routes or np.allclose(np.nanmean(np.asarray(routes, float), 0), r[3:6], equal_nan=True)
