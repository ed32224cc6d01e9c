"""reproduce/spread.py against numpy (mean, sample std over seeds and routes), the order rule, and the report's
spread section and tables on a synthetic multi-seed stages.json; the extra seeds' stage commands."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from esm_lit.reproduce.config import get_preset, reproduce_config
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.report import build_markdown, write_report
from esm_lit.reproduce.spread import Stat, aggregate, aggregate_metrics, order_verdict, stat, tables_of
from esm_lit.reproduce.stages import SEEDED, seed_stage_name, stages

FIG5_COLS = ["group", "model", "t", "n_windows", "mse", "cor", "mi"]


def _fig5(rng: np.random.Generator, bias: dict[str, float]) -> dict:
    rows = [[g, m, t, 64, *(rng.uniform(0, 1, 3) + bias[m]).tolist()]
            for g in ("maze", "indoor") for m in bias for t in (32, 1)]
    return {"columns": FIG5_COLS, "table": rows, "metrics": {"fig5/x": float(rng.uniform())}}


def test_stat_and_aggregate_match_numpy():
    rng = np.random.default_rng(0)
    bias = {"BVU": 0.0, "BiClassi": 0.5, "Chance": 1.0}
    results = [_fig5(rng, bias) for _ in range(3)]
    agg = aggregate(tables_of(r)["table"] for r in results)
    assert len(agg) == 2 * 3 * 2
    for key, stats in agg.items():
        k = dict(key)
        assert set(k) == {"group", "model", "t"} and set(stats) == {"n_windows", "mse", "cor", "mi"}
        for j, col in enumerate(("mse", "cor", "mi")):
            vals = np.array([next(r for r in res["table"] if r[:3] == [k["group"], k["model"], k["t"]])[4 + j]
                             for res in results])
            assert stats[col].n == 3
            assert stats[col].mean == pytest.approx(np.mean(vals), abs=1e-12)
            assert stats[col].std == pytest.approx(np.std(vals, ddof=1), abs=1e-12)
    m = aggregate_metrics(r["metrics"] for r in results)
    assert m["fig5/x"].mean == pytest.approx(np.mean([r["metrics"]["fig5/x"] for r in results]))
    one, none = stat([0.25]), stat([float("nan"), None])
    assert one.n == 1 and one.mean == 0.25 and np.isnan(one.std) and none.n == 0


def test_routes_pool_with_seeds_and_free_text_is_not_a_key():
    cols = ["t", "model", "episode", "mse", "note"]
    seeds = [[[448, "ESMN", e, 0.1 * e + s, f"seed {s}"] for e in range(3)] for s in range(2)]
    agg = aggregate((cols, rows) for rows in seeds)
    (key, stats), = agg.items()
    assert dict(key) == {"t": 448, "model": "ESMN"}
    vals = [r[3] for rows in seeds for r in rows]
    assert stats["mse"].n == 6 and stats["mse"].std == pytest.approx(np.std(vals, ddof=1))


@pytest.mark.parametrize("a,b,better,verdict", [
    (Stat(0.9, 0.01, 3), Stat(0.8, 0.02, 3), "max", "holds beyond the spread"),
    (Stat(0.9, 0.2, 3), Stat(0.8, 0.02, 3), "max", "holds on the mean, within the spread"),
    (Stat(0.05, 0.01, 3), Stat(0.02, 0.01, 3), "min", "reversed beyond the spread"),
    (Stat(0.9, float("nan"), 1), Stat(0.8, 0.01, 3), "max", "holds beyond the spread"),  # a single value: std 0
    (Stat(0.9, float("nan"), 1), Stat(0.8, float("nan"), 1), "max", "holds, one value each (no spread to judge)"),
    (Stat(0.3, 0.1, 2), Stat(0.3, 0.2, 2), "min", "equal means"),
    (Stat(float("nan"), float("nan"), 0), Stat(0.8, 0.01, 3), "max", "n/a"),
])
def test_order_verdict(a, b, better, verdict):
    assert order_verdict(a, b, better)[0] == verdict


def test_order_verdict_checks_its_direction():
    with pytest.raises(ValueError, match="better='up'"):
        order_verdict(Stat(1, 0, 2), Stat(0, 0, 2), "up")


def test_extra_seeds_rerun_the_seeded_stages_with_their_own_seed_and_checkpoints():
    p = get_preset("smoke")
    assert p.extra_seeds == [1]
    ctx = Context(p, Path("/OUT"), "csv", 1, 0)
    all_stages = stages(p)
    ctx.results = {s.name: {"status": "ok", "result": {"last_ckpt": f"/CKPT/{s.name}/last.ckpt"}}
                   for s in all_stages if s.kind == "fit"}
    names = [s.name for s in all_stages]
    assert names == [s.name for s in stages()] + [seed_stage_name(n, 1) for n in names if n in SEEDED]
    assert set(SEEDED) <= set(names)  # every fit but the Doom ones (run for the run's seed only: reproduce/doom.py)
    assert {s.name for s in stages() if s.kind == "fit" and "doom" not in s.name} <= set(SEEDED)
    by = {s.name: s for s in all_stages}
    seen = set()
    for s in all_stages:  # every need is an earlier stage, of the same seed where it is seeded
        assert set(s.needs) <= seen, s.name
        seen.add(s.name)
    assert by["train_bvu@seed1"].needs == ("pretrain_bvu@seed1",)
    argv = by["train_bvu@seed1"].argv(ctx)
    assert "seed=1" in argv and "seed=0" not in argv and argv[-1] == "experiment_name=train_bvu@seed1"
    assert "model.init_from=/CKPT/pretrain_bvu@seed1/last.ckpt" in argv
    t1 = by["eval_table1@seed1"].argv(ctx)
    assert "out_dir=/OUT/eval/table1@seed1" in t1 and t1[-1] == "posegraph=false"  # the preset's seed_evals
    assert "esmn_ckpt=/CKPT/finetune_esmn@seed1/last.ckpt" in t1 and "bvu_ckpt=/CKPT/train_bvu@seed1/last.ckpt" in t1
    base = by["eval_table1"].argv(ctx)
    assert "posegraph=false" not in base and "bvu_ckpt=/CKPT/train_bvu/last.ckpt" in base
    assert by["generate_maze"].argv(ctx)[-1] == "dataset.seed=0"  # the data stays the same for every seed


@pytest.mark.parametrize("argv,message", [
    (["extra_seeds=[1,1]"], "extra_seeds: [1, 1] must be distinct"),
    (["extra_seeds=[0]"], "differ from seed=0"),
    (["+seed_evals.fig4=['every=2']"], "seed_evals: ['fig4'] are not evaluations that run per seed"),
])
def test_bad_seed_settings_fail_naming_the_key(argv, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        reproduce_config(["preset=smoke", *argv])


def test_report_gives_mean_and_std_over_seeds_and_the_order_verdicts(tmp_path):
    rng = np.random.default_rng(1)
    bias = {"BVU": 0.0, "BiClassi": 0.5, "Chance": 1.0}
    results: dict = {"_meta": {"preset": "smoke", "seed": 0}}
    runs = [_fig5(rng, bias) for _ in range(2)]
    fig6_cols = ["method", "matching", "average_precision", "precision_at_full_recall", "recall@1", "n_frames"]
    fig6 = [{"columns": fig6_cols, "table": [["PU", "view", 0.95 + 0.01 * i, 0.9, 0.8, 100],
                                             ["BoW", "view", 0.90, 0.92 - 0.1 * i, 0.7, 100]],
             "view_overlap_table": [["PU", "view", 0.97, 0.95, 0.9, 100]]} for i in range(2)]
    for i, s in enumerate((0, 1)):
        name = "eval_fig5_indoor" if i == 0 else "eval_fig5_indoor@seed1"
        results[name] = {"status": "ok", "seconds": 1.0, "argv": ["esm-lit", "evaluate", "fig5"], "result": runs[i]}
        results["eval_fig6" if i == 0 else "eval_fig6@seed1"] = {"status": "ok", "seconds": 1.0, "argv": [],
                                                                  "result": fig6[i]}
    (tmp_path / "stages.json").write_text(json.dumps(results))
    ctx = Context(get_preset("smoke"), tmp_path, "csv", 1, 0)
    md = build_markdown(ctx)
    sec = md[md.index("## Spread over training seeds"):]
    row = next(r for r in runs[0]["table"] if r[:3] == ["indoor", "BVU", 32])
    row1 = next(r for r in runs[1]["table"] if r[:3] == ["indoor", "BVU", 32])
    mse = np.array([row[4], row1[4]])
    assert f"{mse.mean():.3f} ± {np.std(mse, ddof=1):.3f}" in sec
    assert "| fig5_indoor | indoor | — | BVU | 2 | 64 |" in sec
    assert "| fig5_indoor | group=indoor, t=32 | BVU > BiClassi |" in sec
    ap = np.array([0.95, 0.96])
    assert f"| matching=view | PU | 2 | {ap.mean():.3f} ± {np.std(ap, ddof=1):.3f} |" in sec
    assert "| view-overlap matching=view | PU | 2 | 0.970 ± 0.000 |" in sec
    verdict = order_verdict(stat(ap), stat([0.90, 0.90]), "max")[0]
    assert f"| fig6 | matching=view | PU > BoW | AP: {verdict}" in sec and verdict == "holds beyond the spread"
    assert "P@R=1: holds on the mean, within the spread (+0.030 vs 0.071)" in sec  # BoW's P@R=1 spreads
    assert "@seed1" not in md.split("## Spread over training seeds")[0].split("## Results at a glance")[1]
    write_report(ctx)
    table = list(csv.DictReader((tmp_path / "spread" / "fig6_table.csv").open()))
    pu = next(r for r in table if r["method"] == "PU")
    assert float(pu["average_precision"]) == pytest.approx(ap.mean())
    assert float(pu["average_precision_std"]) == pytest.approx(np.std(ap, ddof=1))
    assert int(pu["recall@1_n"]) == 2 and (tmp_path / "spread" / "fig6_view_overlap_table.csv").is_file()
    assert (tmp_path / "spread" / "fig5_indoor_metrics.csv").is_file()


def test_table1_pools_routes_and_seeds_when_it_keeps_a_per_route_table(tmp_path):
    rng = np.random.default_rng(2)
    cols = ["t", "model", "episode", "mse", "cor", "mi"]
    per_seed = [[[448, m, e, *rng.uniform(0, 1, 3).tolist()] for m in ("ESMN", "HDU+BVU") for e in range(3)]
                for _ in range(2)]
    results: dict = {"_meta": {"preset": "smoke", "seed": 0}}
    for s, rows in enumerate(per_seed):
        mean_rows = [[448, m, 3, *np.mean([r[3:] for r in rows if r[1] == m], axis=0).tolist()]
                     for m in ("ESMN", "HDU+BVU")]
        results["eval_table1" if s == 0 else "eval_table1@seed1"] = {"status": "ok", "seconds": 1.0, "argv": [],
            "result": {"columns": ["t", "model", "n_episodes", "mse", "cor", "mi"], "table": mean_rows,
                       "per_route_table": rows, "per_route_columns": cols}}
    (tmp_path / "stages.json").write_text(json.dumps(results))
    md = build_markdown(Context(get_preset("smoke"), tmp_path, "csv", 1, 0))
    cor = np.array([r[4] for rows in per_seed for r in rows if r[1] == "ESMN"])
    assert "n: values pooled over the test routes and the seeds" in md
    assert "| t=448 | ESMN | 6 | " in md and f"{cor.mean():.3f} ± {np.std(cor, ddof=1):.3f}" in md
