"""The Doom stages of esm-lit reproduce (reproduce/doom.py): their commands from the presets, the fixed splits of
the levels the presets name, the combined simulator + Doom training folder (reproduce/doom_data.py), Figure 6's
admission of Doom episodes, and the report's Doom section (reproduce/doom_report.py)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from data_modules.episode_windows import EpisodeWindowDataModule
from esm_lit.cli import main as cli
from esm_lit.doom.splits import fixed_split, is_heldout
from esm_lit.doom.wad import resolve_level
from esm_lit.episodes import episode_dirs, read_manifest
from esm_lit.evaluation.fig6 import _distinct_places
from esm_lit.reproduce.config import get_preset, preset_names
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.doom_data import combine_roots, main as combine_main
from esm_lit.reproduce.doom_report import doom_section, transfer_rows
from esm_lit.reproduce.report import build_markdown
from esm_lit.reproduce.stages import SEEDED, stages

DOOM = ["generate_doom", "generate_doom_long", "generate_doom_heldout", "combine_sim_doom", "pretrain_bvu_doom",
        "pretrain_biclassi_doom", "pretrain_bvu_sim_doom", "eval_doom_fig5", "eval_doom_transfer_sim",
        "eval_doom_fig6", "eval_doom_table1", "eval_doom_heldout"]


def _levels(overrides: list[str]) -> list[str]:
    got = [o.split("=", 1)[1] for o in overrides if o.startswith("dataset.levels=")]
    return got[0].strip("[]").split(",") if got else []


def _ctx(name: str, out: Path = Path("/OUT")) -> Context:
    ctx = Context(get_preset(name), out, "csv", 2, 0)
    ctx.results = {s.name: {"status": "ok", "result": {"last_ckpt": f"/CKPT/{s.name}/last.ckpt"}}
                   for s in stages() if s.kind == "fit"}
    return ctx


def test_doom_stages_run_last_once_and_read_the_right_checkpoints():
    names = [s.name for s in stages(get_preset("quick"))]
    assert [n for n in names if "doom" in n] == DOOM  # for the run's seed only, never per extra seed
    assert not set(DOOM) & set(SEEDED)
    assert names.index("generate_doom") > names.index("sweep_masks") and names[-1].startswith("eval_")
    got = {s.name: s.argv(_ctx("quick")) for s in stages() if s.name in DOOM}
    assert got["combine_sim_doom"] == ["out_dir=/OUT/data/sim_doom", "roots=/OUT/data/maze,/OUT/data/doom"]
    assert "data.root=/OUT/data/sim_doom" in got["pretrain_bvu_sim_doom"]
    assert got["pretrain_biclassi_doom"][-1] == "experiment_name=pretrain_biclassi_doom"
    assert "model.mapper=biclassi" in got["pretrain_biclassi_doom"] and "data.root=/OUT/data/doom" in \
        got["pretrain_biclassi_doom"]
    fig5 = got["eval_doom_fig5"]
    assert fig5[:4] == ["evaluate", "fig5", "out_dir=/OUT/eval/doom_fig5", "logger=csv"]
    assert {"root=/OUT/data/doom", "models.BVU_sim=/CKPT/pretrain_bvu/last.ckpt",
            "models.BVU_doom=/CKPT/pretrain_bvu_doom/last.ckpt",
            "models.BVU_both=/CKPT/pretrain_bvu_sim_doom/last.ckpt",
            "models.BiClassi_doom=/CKPT/pretrain_biclassi_doom/last.ckpt", "models.Chance=chance"} == set(fig5[4:])
    assert "root=/OUT/data/maze" in got["eval_doom_transfer_sim"]
    assert "root=/OUT/data/doom_heldout" in got["eval_doom_heldout"]
    assert "pu_ckpt=/CKPT/pretrain_pu/last.ckpt" in got["eval_doom_fig6"]
    assert "root=/OUT/data/doom_long" in got["eval_doom_table1"] and \
        "esmn_ckpt=/CKPT/finetune_esmn/last.ckpt" in got["eval_doom_table1"]


@pytest.mark.parametrize("name", ["quick", "paper", "smoke"])
def test_presets_keep_the_fixed_doom_splits(name):
    """Train/val/test levels by doom/splits.py; the Table I route on test levels; freedoom1 only held out."""
    p = get_preset(name)
    assert {"doom", "doom_long", "doom_heldout"} <= set(p.datasets)
    assert {"pretrain_bvu_doom", "pretrain_biclassi_doom", "pretrain_bvu_sim_doom"} <= set(p.stages)
    doom = _levels(p.datasets["doom"])
    if doom:  # an explicit subset: one of each split at least, every freedoom2 test level in quick
        splits = [fixed_split(resolve_level(lv)) for lv in doom]
        assert {"train", "val", "test"} <= set(splits) and not any(is_heldout(resolve_level(lv)) for lv in doom)
        if name == "quick":
            assert [lv for lv, s in zip(doom, splits) if s == "test"] == [f"freedoom2.wad:MAP{i}" for i in range(25, 33)]
    assert all(fixed_split(resolve_level(lv)) == "test" and not is_heldout(resolve_level(lv))
               for lv in _levels(p.datasets["doom_long"]))
    assert "dataset=vizdoom_heldout" in p.datasets["doom_heldout"]
    assert all(is_heldout(resolve_level(lv)) for lv in _levels(p.datasets["doom_heldout"]))
    t_values = [o for o in p.evals.get("doom_table1", []) if o.startswith("t_values=")]
    steps = [o for o in p.datasets["doom_long"] if o.startswith("dataset.maps.global_steps=")]
    assert [t.split("=")[1] for t in t_values] == [s.split("=")[1] for s in steps] or not t_values and \
        steps == ["dataset.maps.global_steps=[448,1580]"]  # Table I's default t


def test_fig6_admits_doom_levels_and_the_digit_mazes_only():
    assert _distinct_places({"name": "doom:freedoom2.wad:MAP25", "kind": "doom"})
    assert _distinct_places({"name": "maze6_digits", "kind": "maze"})
    assert not _distinct_places({"name": "maze6", "kind": "maze"})


def _tiny(root: Path, worlds: str, size: int = 32) -> Path:
    assert cli(["generate", "dataset=quick", f"out_dir={root}", "progress=false", "preview=false",
                f"dataset.worlds={worlds}", "dataset.episodes_per_world=1", "dataset.steps=40",
                "dataset.loop_closure_worlds=[]", f"dataset.maps.size={size}"]) == 0
    return root


@pytest.mark.slow
def test_combined_folder_reads_as_both_datasets(tmp_path):
    a, b = _tiny(tmp_path / "a", "[maze1,maze5,maze6]"), _tiny(tmp_path / "b", "[maze2]")
    out = combine_roots(tmp_path / "ab", [a, b])
    m = read_manifest(out)
    for split in ("train", "val", "test"):
        want = [d.name for r in (a, b) if split in read_manifest(r)["splits"] for d in episode_dirs(r, split)]
        assert m["splits"][split] == want
    dm = EpisodeWindowDataModule(root=str(out), window=1, batch_size=4, image_size=32)
    dm.setup("fit")
    n = sum(json.loads((d / "meta.json").read_text())["n_steps"] for r in (a, b) for d in episode_dirs(r, "train"))
    assert len(dm.train_dataloader().dataset) == n
    src, dst = episode_dirs(b, "train")[0], out / "train" / episode_dirs(b, "train")[0].name
    assert np.array_equal(np.load(src / "frames.npy"), np.load(dst / "frames.npy"))
    with pytest.raises(ValueError, match="world 'maze1' is also in an earlier root"):
        combine_roots(tmp_path / "aa", [a, a])
    c = _tiny(tmp_path / "c", "[maze3]", size=16)
    with pytest.raises(ValueError, match=r"sensor \['map_size'\]"):
        combine_roots(tmp_path / "ac", [a, c])
    assert not (tmp_path / "ac").exists() and combine_main([f"out_dir={tmp_path / 'x'}"]) == 2


def _fig5_result(rows: list[list]) -> dict:
    cols = ["group", "model", "t", "n_windows", "mse", "cor", "mi"]
    return {"status": "ok", "result": {"columns": cols, "table": rows, "run_dir": "/nowhere"}}


def test_report_doom_section_has_every_table_and_the_transfer_rows(tmp_path):
    results = {
        "eval_doom_fig5": _fig5_result([["doom", "BVU_doom", 32, 8, 0.01, 0.9, 0.8], ["doom", "BVU_doom", 1, 8, 0.1,
                                                                                      0.2, 0.1],
                                        ["doom", "BVU_sim", 32, 8, 0.05, 0.5, 0.4],
                                        ["doom", "Chance", 32, 8, 0.3, 0.0, 0.0]]),
        "eval_doom_transfer_sim": _fig5_result([["maze", "BVU_doom", 32, 6, 0.07, 0.6, 0.5],
                                                ["maze", "BVU_sim", 32, 6, 0.02, 0.9, 0.9]]),
        "eval_doom_heldout": _fig5_result([["doom", "BVU_doom", 32, 3, 0.02, 0.8, 0.7]]),
        "eval_doom_table1": {"status": "failed", "error": "RuntimeError: boom"},
    }
    ctx = Context(get_preset("quick"), tmp_path, "csv", 1, 0)
    ctx.results = results
    rows = transfer_rows(ctx)
    assert rows == [["simulator", "Doom test (freedoom2)", 8, 0.05, 0.5, 0.4],
                    ["simulator", "simulator test (maze)", 6, 0.02, 0.9, 0.9],
                    ["Doom (freedoom2 train)", "Doom test (freedoom2)", 8, 0.01, 0.9, 0.8],
                    ["Doom (freedoom2 train)", "simulator test (maze)", 6, 0.07, 0.6, 0.5]]
    md = "\n".join(doom_section(ctx))
    assert "## Doom (ViZDoom / Freedoom)" in md and "| freedoom1 (held out) | BVU_doom | 3 | 0.0200 |" in md
    assert "`eval_doom_table1` failed: RuntimeError: boom" in md and "`eval_doom_fig6` not run yet." in md
    (tmp_path / "stages.json").write_text(json.dumps(results))
    full = build_markdown(Context(get_preset("quick"), tmp_path, "csv", 1, 0))
    assert full.count("## Doom (ViZDoom / Freedoom)") == 1 and "## doom_fig5" not in full
    assert all(name in preset_names() for name in ("quick", "smoke"))
