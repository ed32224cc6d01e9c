"""esm-lit reproduce: the presets (conf/reproduce/*.yaml) and their stage commands, argument checks, stage
resume, the report; esm-lit evaluate: key checks."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from esm_lit.cli import main
from esm_lit.evaluation.cli import parse_kwargs
from esm_lit.reproduce.config import get_preset, preset_names, reproduce_config
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.report import build_markdown, markdown_to_html, write_report
from esm_lit.reproduce.stages import stages

#: every stage's argv as the Python presets of commit 5d9a6df built them (reproduce/presets.py, before the presets
#: became conf/reproduce/*.yaml), for a run in /OUT/reproduce whose fit stages left /CKPT/<stage>/last.ckpt
ARGV_BEFORE = json.loads((Path(__file__).parent / "stage_argv_5d9a6df.json").read_text())


def _argv(ctx: Context) -> dict[str, list[str]]:
    ctx.results = {s.name: {"status": "ok", "result": {"last_ckpt": f"/CKPT/{s.name}/last.ckpt"}}
                   for s in stages() if s.kind == "fit"}
    return {s.name: s.argv(ctx) for s in stages()}


@pytest.mark.parametrize("name", sorted(ARGV_BEFORE))
def test_yaml_presets_give_the_stage_commands_of_the_python_presets(name):
    before = ARGV_BEFORE[name]
    ctx = Context(get_preset(name), Path(before["out_dir"]), before["logger"], before["workers"], before["seed"])
    new = {s.name for s in stages()} - {s[0] for s in before["stages"]}  # added since (issue 21: eval_video, ...)
    assert "eval_video" in new  # the old stages keep their order, kinds, needs and argv
    assert [[s.name, s.kind, list(s.needs)] for s in stages() if s.name not in new] == before["stages"]
    got = _argv(ctx)
    assert got.keys() - new == before["argv"].keys()
    for stage, argv in before["argv"].items():
        assert got[stage] == argv, stage
    names = [s.name for s in stages()]
    assert names.index("eval_video") == names.index("eval_table1") + 1
    out = before["out_dir"]
    steps = {"quick": 300, "paper": 600, "smoke": 40}[name]
    assert got["eval_video"] == ["evaluate", "video", f"out_dir={out}/eval/video", f"logger={before['logger']}",
                                 f"root={out}/data/maze_long", "esmn_ckpt=/CKPT/finetune_esmn/last.ckpt",
                                 "split=test", "episode=0", f"max_steps={steps}"]
    assert names.index("eval_planner") > names.index("eval_table1")
    planner_extra = {"quick": ["max_steps=448", "n_goals=10", "max_episodes=1"], "paper": [],
                     "smoke": ["max_steps=40", "n_goals=5"]}[name]
    assert got["eval_planner"] == ["evaluate", "planner", f"out_dir={out}/eval/planner", f"logger={before['logger']}",
                                   f"root={out}/data/maze_long", "bvu_ckpt=/CKPT/train_bvu/last.ckpt",
                                   "pu_ckpt=/CKPT/pretrain_pu/last.ckpt",
                                   "corrector_ckpt=/CKPT/pretrain_corrector/last.ckpt", f"seed={before['seed']}",
                                   *planner_extra]


def test_an_override_of_the_preset_changes_only_what_it_names(tmp_path):
    base = reproduce_config(["preset=quick", f"out_dir={tmp_path}"])
    assert base.name == "quick" and base.out_dir == str(tmp_path) and base.logger == "wandb" and base.workers == 2
    changed = reproduce_config(["preset=quick", "sweeps.lambda_values=[0.25,0.75]", "seed=3", "only=[sweep_lambda]",
                                "stages.train_bvu=['trainer.max_epochs=1']", "workers=1"])
    assert changed.sweeps.lambda_values == [0.25, 0.75] and changed.seed == 3 and changed.only == ["sweep_lambda"]
    a = _argv(Context(base, Path("/OUT"), "csv", 2, base.seed))
    b = _argv(Context(changed, Path("/OUT"), "csv", 2, base.seed))
    differ = {k for k in a if a[k] != b[k]}
    assert differ == {"train_bvu", "sweep_lambda"}
    assert "model.lam=0.25,0.75" in b["sweep_lambda"] and "model.lam=0.25,0.5,0.75" in a["sweep_lambda"]
    assert "trainer.max_epochs=1" in b["train_bvu"] and "trainer.max_epochs=2" in a["train_bvu"]
    assert [x for x in b["train_bvu"] if x.startswith(("trainer.", "data.batch", "model.mapper"))] == \
        ["trainer.max_epochs=1"]  # the preset's list is replaced as a whole


def test_every_preset_file_names_itself():
    assert {"quick", "paper", "smoke"} <= set(preset_names())
    for name in preset_names():
        assert get_preset(name).name == name


@pytest.mark.parametrize("argv,message", [
    (["presett=quick"], "unknown key 'presett'"),
    (["preset=nope"], "preset='nope' is unknown; choose one of"),
    (["only=[train_everything]"], "only: unknown stage(s) ['train_everything']"),
    (["force=train_bvu,eval_fig4"], "Ambiguous value for argument 'force=train_bvu,eval_fig4' (a list is key=[a,b])"),
    (["workers=two"], "workers: Value 'two' of type 'str' could not be converted to Integer"),
    (["sweeps.lambda_valuse=[0.5]"], "unknown key 'sweeps.lambda_valuse'"),
    (["sweeps.lambda_values=[0.5,1.5]"], "sweeps.lambda_values: [1.5] must be in (0, 1)"),
    (["sweeps.recent_windows=[]"], "sweeps.recent_windows is empty"),
    (["sweeps.mask_overrides=[limit_val_batches]"], "sweeps.mask_overrides: ['limit_val_batches'] are not key=value"),
])
def test_unknown_keys_values_and_presets_fail_before_work(argv, message, tmp_path, capsys):
    assert main(["reproduce", *argv, f"out_dir={tmp_path / 'r'}"]) == 2
    err = capsys.readouterr().err
    assert f"esm-lit reproduce: {message}" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "r").exists()


def test_help_lists_the_stages_and_the_composed_preset(capsys):
    assert main(["reproduce", "--help", "preset=paper", "seed=4"]) == 0
    out = capsys.readouterr().out
    assert "stages: generate_maze, generate_indoor," in out and "sweep_masks" in out
    assert "name: paper" in out and "seed: 4" in out and "presets: paper, quick, smoke" in out


def test_every_preset_covers_every_dataset_and_training_stage():
    names = [s.name for s in stages()]
    assert names.index("pretrain_bvu") < names.index("train_bvu") < names.index("finetune_esmn")
    for p in map(get_preset, preset_names()):
        assert set(p.datasets) == {"maze", "indoor", "maze_digits", "maze_long", "fresh", "fresh_digits", "doom",
                                   "doom_long", "doom_heldout"}  # Doom: tests/reproduce/test_doom_stages.py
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


def test_report_embeds_the_video_gif_and_links_the_mp4(tmp_path):
    run_dir = tmp_path / "eval" / "video"
    _png(run_dir / "esmn_video_last.png")
    (run_dir / "esmn_video.gif").write_bytes(b"GIF89a")
    (run_dir / "esmn_video.mp4").write_bytes(b"mp4")
    results = {"_meta": {"preset": "quick"},
               "eval_video": {"status": "ok", "seconds": 3.0, "argv": ["esm-lit", "evaluate", "video", "root=x"],
                              "result": {"title": "A video", "run_dir": str(run_dir), "columns": ["episode", "steps"],
                                         "table": [["maze1_ep0", 300]]}}}
    (tmp_path / "stages.json").write_text(json.dumps(results))
    ctx = Context(get_preset("quick"), tmp_path, "csv", 1, 0)
    md = build_markdown(ctx)
    assert "![esmn_video](eval/video/esmn_video.gif)" in md and "[esmn_video.mp4](eval/video/esmn_video.mp4)" in md
    assert "| maze1_ep0 | 300 |" in md and "The last frame of the video above" in md
    assert md.index("esmn_video.gif") < md.index("esmn_video_last.png")  # the GIF first, under the stage's header
    html = write_report(ctx).with_suffix(".html").read_text()
    assert "<img alt='esmn_video' src='eval/video/esmn_video.gif'>" in html
    assert "<a href='eval/video/esmn_video.mp4'>esmn_video.mp4</a>" in html
    del results["eval_video"]["result"]["run_dir"]  # not run / nothing on disk: no section, no error
    (tmp_path / "stages.json").write_text(json.dumps(results))
    assert "esmn_video.gif" not in build_markdown(Context(get_preset("quick"), tmp_path, "csv", 1, 0))


def test_markdown_to_html_escapes_text():
    html = markdown_to_html("# T <x>\n\n| a | b |\n|---|---|\n| <1> | **2** |\n", "t")
    assert "<h1>T &lt;x&gt;</h1>" in html and "<td>&lt;1&gt;</td>" in html and "<td><b>2</b></td>" in html


def test_evaluate_checks_keys_against_the_evaluation(capsys):
    with pytest.raises(ValueError, match="fig5: unknown key 'modles'"):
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
    assert "## Doom (ViZDoom / Freedoom)" in md and "| freedoom1 (held out) | BVU_doom |" in md  # reproduce/doom.py
    assert (out / "data" / "sim_doom" / "manifest.json").is_file() and "data/doom/preview_test.png" in md
    # the second training seed (extra_seeds=[1]): its own fits and evaluations, and the spread section
    assert states["train_bvu@seed1"]["argv"][-1] == "experiment_name=train_bvu@seed1"
    assert "seed=1" in states["train_bvu@seed1"]["argv"] and "seed=0" in states["train_bvu"]["argv"]
    assert states["eval_table1@seed1"]["argv"][-1] == "posegraph=false"
    assert "## Spread over training seeds" in md and "| fig5_fresh | maze | maze:seed=9101 | BVU | 2 |" in md
    assert (out / "spread" / "fig6_table.csv").is_file() and "Figure 5, fresh indoor, t = 32" in md
    rows = {(r[0], r[1]): r for r in states["eval_table1"]["result"]["table"]}
    for t in (64, 160):  # the smoke data stores the GT seen by both steps: no fallback note
        assert {"HDU+BVU", "ESMN", "ESMN (fine-tuned, ours)", "ESMN + registration (ours)",
                "HDU+BVU, true egomotion (ours)"} <= {m for (tt, m) in rows if tt == t}
        assert rows[(t, "HDU+BVU")][-1] == ""
    before = (out / "stages.json").read_text()
    assert main(["reproduce", "preset=smoke", f"out_dir={out}", "logger=csv", "workers=1"]) == 0
    after = json.loads((out / "stages.json").read_text())
    assert {k: v["seconds"] for k, v in after.items() if not k.startswith("_")} == \
        {k: v["seconds"] for k, v in json.loads(before).items() if not k.startswith("_")}


def test_each_stage_prints_one_line_with_its_time(tmp_path, capsys, monkeypatch):
    """``reproduce: stage NAME ok in N s`` after each stage run (failed: with its error; skipped: what it needs)."""
    from esm_lit.reproduce import pipeline

    calls = []

    def fake_cli(argv):  # the in-process esm-lit command of a stage: generate succeeds, fit fails
        calls.append(argv[0])
        return 0 if argv[0] == "generate" else 1

    monkeypatch.setattr(pipeline, "cli_main", fake_cli)
    pipeline.run(["preset=smoke", f"out_dir={tmp_path}", "only=[generate_maze,pretrain_bvu,train_bvu]"])
    out = capsys.readouterr().out
    assert re.search(r"^reproduce: stage generate_maze ok in \d+ s$", out, re.M), out
    assert re.search(r"^reproduce: stage pretrain_bvu failed in \d+ s: RuntimeError: stage pretrain_bvu failed "
                     r"\(exit code 1\)", out, re.M), out
    assert re.search(r"^reproduce: stage train_bvu skipped \(needs \['pretrain_bvu'\]\)$", out, re.M), out
    assert calls == ["generate", "fit"]


def test_report_has_the_planner_section_with_its_table_and_figure(tmp_path):
    run_dir = tmp_path / "eval" / "planner"
    _png(run_dir / "planner_paths.png")
    (run_dir / "planner.md").write_text("| model | success_rate |\n|---|---|\n| ESMN | 0.6000 |\n")
    results = {"_meta": {"preset": "quick", "commit": "abc1234", "seed": 0, "python": "3.11"},
               "eval_planner": {"status": "ok", "seconds": 30.0, "argv": ["esm-lit", "evaluate", "planner"],
                                "result": {"title": "The map put to use", "run_dir": str(run_dir)}}}
    (tmp_path / "stages.json").write_text(json.dumps(results))
    md = build_markdown(Context(get_preset("quick"), tmp_path, "csv", 1, 0))
    section = md[md.index("## planner: The map put to use"):]
    assert "path_length_ratio" in section and "| ESMN | 0.6000 |" in section
    assert "![planner_paths](eval/planner/planner_paths.png)" in section
    assert "*The map put to use (ours): plans on the first test route" in section
