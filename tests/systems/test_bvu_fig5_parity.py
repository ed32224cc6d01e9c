"""`esm-lit test experiment=fig5_mazes` on a BVU checkpoint logs the Figure-5 numbers of `esm-lit evaluate fig5`.

A tiny generated test split (one maze, 2 episodes of 64 steps: 4 windows of 32 steps), one recurrent BVU checkpoint
with a non-default lambda; fig5.run's t = 32 row (MSE, Cor, MI) against the test/map_* the CLI wrote to result.json.
"""
from __future__ import annotations

import json

import lightning as L
import pytest
import torch

from esm_lit.cli import main as cli


@pytest.fixture(scope="module")
def maze_test_split(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "fig5"
    rc = cli(["generate", "dataset=quick", f"out_dir={root}", "progress=false", "preview=false",
              "dataset.worlds=[maze6]", "dataset.episodes_per_world=2", "dataset.steps=64",
              "dataset.loop_closure_worlds=[]", "dataset.sensor.image_size=[32,32]"])
    assert rc == 0
    return root


def _ckpt(system, path) -> str:
    tr = L.Trainer(logger=False, enable_progress_bar=False, enable_model_summary=False, max_steps=0)
    tr.strategy.connect(system)
    tr.save_checkpoint(path)
    return str(path)


@pytest.mark.slow
def test_esm_lit_test_prints_the_fig5_numbers(maze_test_split, tmp_path):
    from esm_lit.evaluation import fig5
    from esm_lit.systems.bvu import BVURecurrentSystem

    torch.manual_seed(0)
    ckpt = _ckpt(BVURecurrentSystem(mapper="small", image_size=32, lam=0.7), tmp_path / "bvu.ckpt")
    out = fig5.run(maze_test_split, tmp_path / "f5", {"BVU": ckpt})
    row = next(r for r in out["table"] if r[1] == "BVU" and r[2] == 32)
    cols = out["columns"]
    want = {k: row[cols.index(k)] for k in ("n_windows", "mse", "cor", "mi")}
    assert want["n_windows"] == 4
    rc = cli(["test", "experiment=fig5_mazes", f"ckpt_path={ckpt}", f"data.root={maze_test_split}",
              f"paths.log_dir={tmp_path / 'logs'}", "run_name=parity", "trainer=cpu", "logger=csv",
              "model.mapper=small", "data.image_size=32", "model.lam=0.7"])
    assert rc == 0
    got = json.loads((tmp_path / "logs" / "fig5_mazes" / "parity" / "result.json").read_text())["metrics"]
    assert got["test/map_count"] == want["n_windows"]
    for key in ("mse", "cor", "mi"):
        assert got[f"test/map_{key}"] == pytest.approx(want[key], abs=1e-6), key
