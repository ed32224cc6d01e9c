"""A tiny Hydra multirun: one job fails, one returns NaN, the sweep goes on and the table marks the best run."""
from __future__ import annotations

import csv

from conftest import tiny_overrides
from esm_lit.cli import main


def test_sweep_records_failures_and_marks_best(run_dataset, tmp_path):
    ov = tiny_overrides(run_dataset, tmp_path, "run_name=sw", "trainer.max_epochs=1", "+model.raise_above=0.8",
                        "+model.nan_above=0.6")
    assert main(["fit", "-m", *ov, "model.lam=0.2,0.7,0.9"]) == 0
    sweep = tmp_path / "default" / "sw"
    rows = list(csv.DictReader(open(sweep / "sweep_results.csv")))
    assert [r["status"] for r in rows] == ["ok", "nan", "failed"]
    assert "raise_above" in rows[2]["error"]
    ok = [r for r in rows if r["status"] == "ok"]
    best = min(ok, key=lambda r: float(r["val/loss"]))
    assert [r["best"] for r in rows].count("*") == 1 and best["best"] == "*"
    assert "model.lam=0.2" in rows[0]["overrides"]
    assert (sweep / "sweep_results.md").read_text().count("| * |") == 1
