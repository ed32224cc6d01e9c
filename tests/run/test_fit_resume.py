"""esm-lit fit end to end on the tiny system: run folder, result.json, weights-only checkpoints, resume, test."""
from __future__ import annotations

import json

import torch

from conftest import tiny_overrides
from esm_lit.cli import main


def _fit(root, logs, *extra):
    return main(["fit", *tiny_overrides(root, logs, *extra)])


def test_fit_resume_and_evaluate(run_dataset, tmp_path):
    logs = tmp_path / "logs"
    assert _fit(run_dataset, logs, "run_name=a", "trainer.max_epochs=1") == 0
    folder = logs / "default" / "a"
    res = json.loads((folder / "result.json").read_text())
    assert res["status"] == "ok" and res["resumed_from"] is None and "val/loss" in res["metrics"]
    ckpts = sorted((folder / "checkpoints").glob("*.ckpt"))
    assert {p.name for p in ckpts} >= {"last.ckpt"} and len(ckpts) == 2
    for p in ckpts:  # every checkpoint loads without pickled objects
        ck = torch.load(p, weights_only=True, map_location="cpu")
        assert ck["hyper_parameters"]["lam"] == 0.5 and "state_dict" in ck
    assert (folder / "csv" / "metrics.csv").is_file() and (folder / ".hydra" / "config.yaml").is_file()
    first = torch.load(folder / "checkpoints" / "last.ckpt", weights_only=True)
    # the same command with more epochs continues the same run from last.ckpt
    assert _fit(run_dataset, logs, "run_name=a", "trainer.max_epochs=2") == 0
    res = json.loads((folder / "result.json").read_text())
    assert res["resumed_from"] == str(folder / "checkpoints" / "last.ckpt")
    second = torch.load(folder / "checkpoints" / "last.ckpt", weights_only=True)
    assert second["epoch"] == first["epoch"] + 1 and second["global_step"] == 2 * first["global_step"]
    # test the last checkpoint through the eval entry point
    ov = [o for o in tiny_overrides(run_dataset, logs, "run_name=a") if "last_checkpoint" not in o
          and "progress_bar" not in o]
    assert main(["test", *ov, "ckpt_path=last"]) == 0
    res = json.loads((folder / "result.json").read_text())
    assert res["task"] == "test" and res["ckpt"].endswith("last.ckpt") and "test/loss" in res["metrics"]


def test_ckpt_path_last_without_checkpoint_fails(run_dataset, tmp_path, capsys):
    assert _fit(run_dataset, tmp_path, "run_name=none", "ckpt_path=last") != 0


def test_fit_without_a_logger_runs_with_the_default_callbacks(run_dataset, tmp_path):
    """``logger=none`` keeps every default callback but the LearningRateMonitor (which refuses to run unlogged)."""
    logs = tmp_path / "logs"
    ov = [("logger=none" if o == "logger=csv" else o) for o in tiny_overrides(run_dataset, logs, "run_name=n")]
    assert "logger=none" in ov
    assert main(["fit", *ov, "trainer.max_epochs=1"]) == 0
    folder = logs / "default" / "n"
    assert json.loads((folder / "result.json").read_text())["status"] == "ok"
    assert (folder / "checkpoints" / "last.ckpt").is_file() and not (folder / "csv").exists()
