"""Evaluation outputs: tables round-trip through CSV and Markdown; world groups."""
from __future__ import annotations

import csv

from esm_lit.evaluation._episodes import world_group
from esm_lit.artifacts.files import new_figure, save_figure, write_table


def test_table_csv_and_markdown(tmp_path):
    paths = write_table(tmp_path, "t", ["model", "mse"], [["BVU", 0.0312345], ["Chance", 0.32]], title="T")
    rows = list(csv.reader(open(paths["csv"])))
    assert rows == [["model", "mse"], ["BVU", "0.0312345"], ["Chance", "0.32"]]
    md = paths["md"].read_text().splitlines()
    assert md[0] == "### T" and md[2] == "| model | mse |" and md[4] == "| BVU | 0.0312 |"
    assert not list(tmp_path.glob(".*.tmp"))


def test_figure_is_a_png(tmp_path):
    fig = new_figure(2, 2)
    fig.add_subplot(1, 1, 1).plot([0, 1], [1, 0])
    path = save_figure(fig, tmp_path, "f")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_world_groups():
    assert [world_group(n) for n in ("maze6", "maze6_digits", "indoor5", "maze:seed=3")] == \
        ["maze", "maze", "indoor", "maze"]
