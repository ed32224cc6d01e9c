"""The planner evaluation end to end on a tiny generated long episode with untrained checkpoints: its table, its
figure, and the command line giving the same numbers."""
from __future__ import annotations

import json
import math

import pytest
import torch

from esm_lit.cli import main as cli
from tiny_runs import generate_tiny, save_untrained


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return generate_tiny(tmp_path_factory.mktemp("ds") / "tiny", 48)


def test_planner_table_figure_and_cli(dataset, tmp_path):
    from esm_lit.evaluation import planner
    from esm_lit.systems.bvu import BVUPerFrameSystem
    from esm_lit.systems.pu import PlaceUnitSystem

    torch.manual_seed(0)
    bvu = save_untrained(BVUPerFrameSystem(mapper="small"), tmp_path / "bvu.ckpt")
    pu = save_untrained(PlaceUnitSystem(place_net="small"), tmp_path / "pu.ckpt")
    out = planner.run(dataset, tmp_path / "p", bvu, pu_ckpt=pu, memory_size=64, n_goals=5, max_steps=40,
                      progress=False)
    print(open(tmp_path / "p" / "planner.md").read())
    rows = {r[0]: r for r in out["table"]}
    assert list(rows) == ["HDU+BVU", "ESMN"]
    for r in rows.values():
        assert r[1] >= 1 and r[2] == 5 * r[1]
        assert 0.0 <= r[3] <= r[4] <= 1.0  # a success needs a plan
        assert math.isnan(r[5]) or r[5] >= 1.0 - 1e-9  # the GT-map plan is the shortest safe one
    for f in ("planner.csv", "planner.md", "planner_paths.png"):
        assert (tmp_path / "p" / f).is_file(), f
    assert cli(["evaluate", "planner", f"root={dataset}", f"out_dir={tmp_path / 'cli'}", f"bvu_ckpt={bvu}",
                f"pu_ckpt={pu}", "memory_size=64", "n_goals=5", "max_steps=40", "progress=false",
                "logger=none"]) == 0
    got = json.loads((tmp_path / "cli" / "result.json").read_text())["table"]
    assert [r[:5] for r in got] == [r[:5] for r in out["table"]]


def test_bad_values_name_the_key(tmp_path):
    from esm_lit.evaluation import planner

    for kw, key in (({"n_goals": 0}, "n_goals"), ({"agent_radius_m": -1.0}, "agent_radius_m"),
                    ({"max_steps": 0}, "max_steps")):
        with pytest.raises(ValueError, match=key):
            planner.run(tmp_path, tmp_path / "o", tmp_path / "none.ckpt", **kw)
