"""esm-lit reproduce: argument checks, stage resume, the report; esm-lit evaluate: key checks."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from esm_lit.cli import main
from esm_lit.evaluation.cli import parse_kwargs
from esm_lit.reproduce.pipeline import Context, parse_args, stages
from esm_lit.reproduce.presets import PRESETS, get_preset
from esm_lit.reproduce.report import build_markdown, markdown_to_html, write_report


def test_unknown_keys_and_presets_fail_before_work(tmp_path, capsys):
    with pytest.raises(ValueError, match="unknown key 'presett'"):
        parse_args(["presett=quick"])
    assert main(["reproduce", "preset=nope", f"out_dir={tmp_path}"]) == 2
    assert "preset='nope' is unknown" in capsys.readouterr().err
    assert main(["reproduce", "only=train_everything", f"out_dir={tmp_path}"]) == 2
    assert "unknown stage(s) ['train_everything']" in capsys.readouterr().err
    assert not (tmp_path / "stages.json").exists()


def test_every_preset_covers_every_dataset_and_training_stage():
    names = [s.name for s in stages()]
    assert names.index("pretrain_bvu") < names.index("train_bvu") < names.index("finetune_esmn")
    for p in PRESETS.values():
        assert set(p.datasets) == {"maze", "indoor", "maze_digits", "maze_long"}
        trained = {s.name for s in stages() if s.kind == "fit"}
        assert trained <= set(p.stages), f"preset {p.name} lacks stage budgets for {trained - set(p.stages)}"
    # every stage's needs are earlier stages
    seen = set()
    for s in stages():
        assert set(s.needs) <= seen, s.name
        seen.add(s.name)


def _png(path: Path) -> None:
    import cv2
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.full((8, 8, 3), 200, np.uint8))


def test_report_lists_stages_figures_tables_and_paper_numbers(tmp_path):
    run_dir = tmp_path / "eval" / "fig5_mazes"
    _png(run_dir / "fig5_maze.png")
    _png(run_dir / "csv" / "ignored.png")  # logger internals stay out of the report
    (run_dir / "fig5_table.md").write_text("| model | mse |\n|---|---|\n| BVU | 0.0123 |\n")
    results = {
        "_meta": {"preset": "quick", "commit": "abc1234", "seed": 0, "python": "3.11", "last_run_seconds": 90.0},
        "generate_maze": {"status": "ok", "seconds": 12.0, "argv": ["esm-lit", "generate", "out_dir=x"]},
        "train_bvu": {"status": "failed", "seconds": 0.0, "argv": [], "error": "RuntimeError: boom"},
        "eval_fig5_mazes": {"status": "ok", "seconds": 30.0, "argv": ["esm-lit", "evaluate", "fig5"],
                            "result": {"title": "Figure 5 (test)", "run_dir": str(run_dir)}},
    }
    (tmp_path / "stages.json").write_text(json.dumps(results))
    ctx = Context(get_preset("quick"), tmp_path, "csv", 1, 0)
    md = build_markdown(ctx)
    assert "Commit `abc1234`" in md and "| generate_maze | ok | 12 | `esm-lit generate out_dir=x` |" in md
    assert "RuntimeError: boom" in md and "## fig5_mazes: Figure 5 (test)" in md
    assert "0.0371" in md  # the authors' ESMN maze MSE at t = 32 beside ours
    assert "| BVU | 0.0123 |" in md and "![fig5_maze](eval/fig5_mazes/fig5_maze.png)" in md
    assert "ignored" not in md
    assert md.index("generate_maze") < md.index("train_bvu") < md.index("eval_fig5_mazes")  # pipeline order
    path = write_report(ctx)
    html = path.with_suffix(".html").read_text()
    assert "<img alt='fig5_maze' src='eval/fig5_mazes/fig5_maze.png'>" in html
    assert html.count("<table>") == 4  # stages, results at a glance, paper, ours
    assert "<td>0.0123</td>" in html


def test_markdown_to_html_escapes_text():
    html = markdown_to_html("# T <x>\n\n| a | b |\n|---|---|\n| <1> | **2** |\n", "t")
    assert "<h1>T &lt;x&gt;</h1>" in html and "<td>&lt;1&gt;</td>" in html and "<td><b>2</b></td>" in html


def test_evaluate_checks_keys_against_the_evaluation(capsys):
    with pytest.raises(ValueError, match="unknown key 'modles'"):
        parse_kwargs("fig5", ["root=a", "out_dir=b", "modles.BVU=c"])
    with pytest.raises(ValueError, match="missing required key 'models'"):
        parse_kwargs("fig5", ["root=a", "out_dir=b"])
    kw, logger = parse_kwargs("fig5", ["root=a", "out_dir=b", "models.BVU=c", "models.Chance=chance", "logger=csv"])
    assert kw["models"] == {"BVU": "c", "Chance": "chance"} and logger == "csv"
    assert main(["evaluate", "fig9"]) == 2
    assert "unknown evaluation 'fig9'" in capsys.readouterr().err


@pytest.mark.slow
def test_smoke_pipeline_end_to_end_and_resume(tmp_path):
    """Every stage of the pipeline on tiny data (preset smoke), sweeps included, then a rerun that skips them
    all."""
    out = tmp_path / "r"
    rc = main(["reproduce", "preset=smoke", f"out_dir={out}", "logger=csv", "workers=1"])
    states = json.loads((out / "stages.json").read_text())
    bad = {k: v.get("error") for k, v in states.items() if not k.startswith("_") and v["status"] != "ok"}
    assert rc == 0 and not bad, bad
    md = (out / "report.md").read_text()
    assert "## " in md and ".png)" in md
    # the sweep stages: tables and plots, and every swept value moves its objective
    import csv
    for name in ("lambda", "masks"):
        for f in ("table.csv", "table.md", f"{name}.png"):
            assert (out / "sweeps" / name / f).is_file(), (name, f)
    lam = list(csv.DictReader((out / "sweeps" / "lambda" / "table.csv").open()))
    assert len({r["val/map_cor"] for r in lam}) == len(lam) == 2
    masks = list(csv.DictReader((out / "sweeps" / "masks" / "table.csv").open()))
    assert len(masks) == 4 and all(r["status"] == "ok" for r in masks)
    assert len({r["val/lc_ap"] for r in masks}) > 1
    assert "## Sweeps" in md and "sweeps/masks/masks.png" in md and "Figure 5, indoor, t = 32 | BVU" in md
    rows = {(r[0], r[1]): r for r in states["eval_table1"]["result"]["table"]}
    for t in (64, 160):  # the smoke data stores the GT seen by both steps: no fallback note
        assert {"HDU+BVU", "HDU+BVU+PU+GU", "HDU+BVU+PU+GU (fine-tuned)", "HDU+BVU+PU+GU (registration)",
                "HDU+BVU (true egomotion)"} <= {m for (tt, m) in rows if tt == t}
        assert rows[(t, "HDU+BVU")][-1] == ""
    before = (out / "stages.json").read_text()
    assert main(["reproduce", "preset=smoke", f"out_dir={out}", "logger=csv", "workers=1"]) == 0
    after = json.loads((out / "stages.json").read_text())
    assert {k: v["seconds"] for k, v in after.items() if not k.startswith("_")} == \
        {k: v["seconds"] for k, v in json.loads(before).items() if not k.startswith("_")}
