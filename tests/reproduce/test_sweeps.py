"""esm-lit reproduce's sweep stages (reproduce/sweeps.py) and the report's results and sweeps sections.

The job folders are written as the run layer writes them (``run_dir.write_result`` -> result.json, Hydra's
``.hydra/overrides.yaml``); the expected tables, best rows and heatmap cells are the hand-fed values.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import yaml

from esm_lit.reproduce.config import get_preset
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.pipeline import run
from esm_lit.reproduce.stages import stages
from esm_lit.reproduce.report import build_markdown, write_report
from esm_lit.reproduce.sweeps import grid_of, lambda_argv, masks_argv, summarize, sweep_dir
from esm_lit.run.run_dir import write_result


def _job(folder: Path, num: int, overrides: list[str], metrics: dict, status: str = "ok", error: str = "") -> None:
    job = folder / str(num)
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(["experiment=x", "run_name=reproduce",
                                                                   *overrides]))
    result = {"task": "fit", "status": status, "metrics": metrics}
    if error:
        result["error"] = error
    write_result(job, result)


def _ctx(tmp_path: Path, results: dict | None = None) -> Context:
    if results is not None:
        (tmp_path / "stages.json").write_text(json.dumps(results))
    return Context(get_preset("quick"), tmp_path, "csv", 1, 0)


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_lambda_sweep_table_best_and_plot(tmp_path):
    ctx = _ctx(tmp_path)
    jobs = sweep_dir(ctx, "lambda")
    for i, (lam, cor) in enumerate([(0.25, 0.51), (0.5, 0.74), (0.75, 0.62)]):
        _job(jobs, i, [f"model.lam={lam}"], {"val/map_cor": cor, "val/map_mse": 0.1 * (i + 1), "val/loss": 0.3})
    res = summarize("lambda", ctx)
    out = tmp_path / "sweeps" / "lambda"
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert [(float(r["model.lam"]), float(r["val/map_cor"]), r["best"]) for r in rows] == \
        [(0.25, 0.51, ""), (0.5, 0.74, "*"), (0.75, 0.62, "")]
    assert math.isnan(float(rows[0]["val/map_mi"]))  # not logged: NaN, not a made-up value
    assert res["best"] == {"model.lam": 0.5, "val/map_cor": 0.74}
    md = (out / "table.md").read_text()
    assert "objective val/map_cor (max), the best job marked" in md and "| 1 | 0.5000 | 0.7400 |" in md
    w, h = _png_size(out / "lambda.png")
    assert w > 200 and h > 150


def test_mask_sweep_heatmap_grid_and_failed_job(tmp_path):
    ctx = _ctx(tmp_path)
    jobs = sweep_dir(ctx, "masks")
    cells = {(1.5, 40): (0.9, 0.5), (1.5, 160): (0.8, 0.55), (3.16, 40): (0.6, 0.52)}
    for i, (r, w) in enumerate([(1.5, 40), (1.5, 160), (3.16, 40), (3.16, 160)]):
        ov = [f"model.radius_m={r}", f"model.recent_window={w}"]
        if (r, w) in cells:
            ap, cor = cells[(r, w)]
            _job(jobs, i, ov, {"val/lc_ap": ap, "val/global_map_cor": cor})
        else:
            _job(jobs, i, ov, {}, status="failed", error="RuntimeError: out of memory")
    with pytest.raises(RuntimeError, match=r"sweep masks: 1 of 4 jobs failed: job 3: RuntimeError: out of memory"):
        summarize("masks", ctx)
    out = tmp_path / "sweeps" / "masks"  # the table and plot are written before the stage fails
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok", "ok", "failed"] and rows[0]["best"] == "*"
    from esm_lit.reproduce.sweeps import sweep_rows
    parsed = sweep_rows(jobs, ("model.radius_m", "model.recent_window"), ("val/lc_ap", "val/global_map_cor"))
    ys, xs, ap = grid_of(parsed, ("model.radius_m", "model.recent_window"), "val/lc_ap")
    assert ys == [1.5, 3.16] and xs == [40, 160]
    assert ap[0] == [0.9, 0.8] and ap[1][0] == 0.6 and math.isnan(ap[1][1])
    w, h = _png_size(out / "masks.png")
    assert w > 1.6 * h  # two heatmaps side by side


def test_a_sweep_whose_jobs_never_logged_the_objective_names_it(tmp_path):
    ctx = _ctx(tmp_path)
    jobs = sweep_dir(ctx, "masks")
    for i, r in enumerate((1.0, 2.0)):  # the metric names systems logged before the paper-exact ones
        _job(jobs, i, [f"model.radius_m={r}", "model.recent_window=80"], {"val/global_corr": 0.5, "val/loss": 0.2})
    with pytest.raises(RuntimeError, match=r"no job logged the objective 'val/lc_ap' \(they logged "
                                           r"\['val/global_corr', 'val/loss'\]\)"):
        summarize("masks", ctx)
    with pytest.raises(FileNotFoundError, match="sweep_lambda"):
        summarize("lambda", ctx)


def _ok_stages(tmp_path: Path) -> dict:
    ck = {s: {"status": "ok", "seconds": 1.0, "result": {"last_ckpt": str(tmp_path / f"{s}.ckpt")}}
          for s in ("pretrain_bvu", "train_bvu", "pretrain_pu", "pretrain_corrector", "finetune_esmn")}
    gen = {s: {"status": "ok", "seconds": 1.0, "result": {}} for s in ("generate_maze", "generate_maze_long")}
    return {"_meta": {"preset": "quick"}, **ck, **gen}


def test_sweep_argv_runs_jobs_where_the_stage_reads_them(tmp_path):
    """The multirun's hydra.sweep.dir, as Hydra composes it from the stage's argv, is the folder the stage reads."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from esm_lit.config import conf_dir, register_schemas
    ctx = _ctx(tmp_path, _ok_stages(tmp_path))
    lam = lambda_argv(ctx)
    assert lam[:2] == ["fit", "-m"] and "model.lam=0.25,0.5,0.75" in lam
    assert f"model.init_from={tmp_path / 'pretrain_bvu.ckpt'}" in lam and "optimized_metric=val/map_cor" in lam
    masks = masks_argv(ctx)
    assert masks[:2] == ["validate", "-m"] and f"ckpt_path={tmp_path / 'finetune_esmn.ckpt'}" in masks
    assert "model.radius_m=1.5,3.1622776601683795" in masks and "model.recent_window=40,160" in masks
    register_schemas()
    GlobalHydra.instance().clear()
    for name, argv, config in (("lambda", lam, "train"), ("masks", masks, "eval")):
        one_job = [a.split(",")[0] if a.startswith(("model.lam=", "model.radius_m=", "model.recent_window="))
                   else a for a in argv[2:]]
        with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
            cfg = compose(config, overrides=one_job, return_hydra_config=True)
            assert Path(OmegaConf.select(cfg, "hydra.sweep.dir")) == sweep_dir(ctx, name)
        GlobalHydra.instance().clear()


def test_finished_sweep_stage_is_skipped_on_rerun(tmp_path):
    results = _ok_stages(tmp_path)
    results["sweep_lambda"] = {"status": "ok", "seconds": 42.0, "argv": ["esm-lit", "fit", "-m"],
                               "result": {"best": {"model.lam": 0.5, "val/map_cor": 0.7}}}
    _ctx(tmp_path, results)
    report, failed = run([f"out_dir={tmp_path}", "only=[sweep_lambda]", "logger=csv"])
    after = json.loads((tmp_path / "stages.json").read_text())
    assert not failed and after["sweep_lambda"]["seconds"] == 42.0
    assert not (tmp_path / "logs").exists()  # nothing was run
    assert "| lambda search | best | model.lam=0.5000, val/map_cor=0.7000 | — | no paper number |" in \
        report.read_text()


def test_report_lists_every_result_with_the_paper_beside_it_and_both_sweeps(tmp_path):
    names = [s.name for s in stages()]
    assert names.index("finetune_esmn") < names.index("sweep_lambda") < names.index("sweep_masks")
    cols = ["group", "model", "t", "n_windows", "mse", "cor", "mi"]
    fig5 = {"columns": cols, "run_dir": str(tmp_path / "none"), "title": "Figure 5",
            "table": [["indoor", "BVU", 32, 9, 0.127, 0.57, 0.74], ["indoor", "BVU", 1, 9, 0.05, 0.9, 1.0],
                      ["indoor", "BiClassi", 32, 9, 0.05, 0.6, 0.3], ["indoor", "Chance", 32, 9, 0.32, 0.0, 0.8]]}
    t1 = {"columns": ["t", "model", "n_episodes", "mse", "cor", "mi", "loop_closures", "note"],
          "run_dir": str(tmp_path / "none"),
          "table": [[448, "ESMN + pose graph (ours)", 2, 0.03, 0.74, 0.4, 3, ""],
                    [1580, "3D-CNN", 2, 0.2, 0.1, 0.0, None, ""]]}
    results = {"_meta": {"preset": "quick"},
               "eval_fig5_indoor": {"status": "ok", "seconds": 1.0, "result": fig5},
               "eval_table1": {"status": "ok", "seconds": 1.0, "result": t1},
               "eval_fig6": {"status": "failed", "seconds": 1.0, "error": "RuntimeError: boom"},
               "sweep_masks": {"status": "failed", "seconds": 1.0, "error": "RuntimeError: sweep masks: job 0"}}
    ctx = _ctx(tmp_path, results)
    lam_jobs = sweep_dir(ctx, "lambda")
    for i, (lam, cor) in enumerate([(0.25, 0.5), (0.75, 0.6)]):
        _job(lam_jobs, i, [f"model.lam={lam}"], {"val/map_cor": cor})
    ctx.results["sweep_lambda"] = {"status": "ok", "seconds": 3.0, "argv": ["esm-lit", "fit", "-m"],
                                   "result": summarize("lambda", ctx)}
    mask_jobs = sweep_dir(ctx, "masks")
    _job(mask_jobs, 0, ["model.radius_m=1.0", "model.recent_window=20"], {}, status="failed", error="boom")
    with pytest.raises(RuntimeError):
        summarize("masks", ctx)  # leaves its table and plot
    md = build_markdown(ctx)
    glance = md[md.index("## Results at a glance"):md.index("## Sweeps")]
    # Figure 5 indoor at t = 32 only, with the paper's ESMN row beside ours and the metrics we miss
    assert "| Figure 5, indoor, t = 32 | BVU | 0.127 / 0.570 / 0.740 | 0.053 / 0.729 / 0.822 (ESMN) | " \
           "**falls short**: MSE, Cor, MI |" in glance
    assert "| Figure 5, indoor, t = 32 | BiClassi | 0.050 / 0.600 / 0.300 | 0.062 / 0.588 / 0.252 (BiClassi) | " \
           "meets or beats |" in glance
    assert "| Chance | 0.320 / 0.000 / 0.800 | 0.321 / -0.000 / 0.713 (Chance) | reference |" in glance
    assert "0.050 / 0.900" not in glance  # the t = 1 row is not Figure 5's result
    assert "- **indoor**: chance's MI (0.800 bits) is above the BVU's (0.740) at t = 32" in glance
    assert "| Table I, t = 448 | ESMN + pose graph (ours) | 0.030 / 0.740 / 0.400 | 0.040 / 0.810 / 0.360 " \
           "(ESMN) | **falls short**: Cor |" in glance
    assert "| Table I, t = 1580 | 3D-CNN | 0.200 / 0.100 / 0.000 | — (3D-CNN) | no paper number |" in glance
    for missing in ("fig4", "fig5_mazes"):
        assert f"| {missing} | — | **not produced** (not run yet) |" in glance
    assert "| fig6 | — | **not produced** (failed: RuntimeError: boom) |" in glance
    assert "| masks | — | **not produced** (failed: RuntimeError: sweep masks: job 0) |" in glance
    sweeps = md[md.index("## Sweeps"):]
    assert "![lambda](sweeps/lambda/lambda.png)" in sweeps and "![masks](sweeps/masks/masks.png)" in sweeps
    assert "**Sweep lambda: model.lam; objective val/map_cor (max), the best job marked in column best**" in sweeps
    assert "| 1 | 0.7500 | 0.6000 |" in sweeps and "Status failed: RuntimeError: sweep masks" in sweeps
    html = write_report(ctx).with_suffix(".html").read_text()
    assert "<img alt='lambda' src='sweeps/lambda/lambda.png'>" in html and "<h2>Sweeps</h2>" in html
    assert "<p><b>Sweep lambda: model.lam;" in html

