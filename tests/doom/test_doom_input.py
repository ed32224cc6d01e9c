"""Bad Doom input fails before any work, naming the file or level: a missing WAD, a file that is not a WAD, a level
not in it, a level with no blocking lines, a start outside free space, and levels outside their fixed split."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from esm_lit.doom.engine import Line, Sector
from esm_lit.doom.level import level_world
from esm_lit.doom.wad import LevelRef, resolve_level
from esm_lit.generation.cli import compose_config, generate
from esm_lit.source_data import SourceDataError

FAST = ["dataset=vizdoom", "dataset.episodes_per_world=1", "dataset.steps=40", "progress=false", "preview=false"]


def _generate(out, *extra):
    return generate(compose_config([*FAST, f"out_dir={out}", *extra]))


def _nothing_written(out):
    assert not (out / "manifest.json").exists()
    assert not out.exists() or not any(p.is_dir() for p in out.iterdir())


def test_missing_wad(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(SourceDataError, match="nowhere/level.wad: WAD file not found"):
        _generate(out, f"dataset.levels=[{tmp_path}/nowhere/level.wad:MAP01]")
    _nothing_written(out)


def test_not_a_wad(tmp_path):
    bad = tmp_path / "notes.wad"
    bad.write_bytes(b"hello, not a doom file at all\n")
    out = tmp_path / "out"
    with pytest.raises(SourceDataError, match=r"notes\.wad: not a WAD file"):
        _generate(out, f"dataset.levels=[{bad}:MAP01]")
    _nothing_written(out)


def test_corrupt_directory(tmp_path):
    bad = tmp_path / "cut.wad"
    bad.write_bytes(b"PWAD" + struct.pack("<ii", 10, 4096))
    with pytest.raises(SourceDataError, match=r"cut\.wad: corrupt WAD"):
        resolve_level(f"{bad}:MAP01")


def test_level_not_in_wad(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(SourceDataError, match=r"freedoom2\.wad: no level 'MAP33'"):
        _generate(out, "dataset.levels=[freedoom2.wad:MAP33]")
    _nothing_written(out)
    with pytest.raises(SourceDataError, match=r"freedoom1\.wad: no level 'MAP01'"):
        resolve_level("freedoom1.wad:MAP01")


def test_wad_with_no_levels(tmp_path):
    empty = tmp_path / "empty.wad"
    empty.write_bytes(b"PWAD" + struct.pack("<ii", 0, 12))
    with pytest.raises(SourceDataError, match=r"empty\.wad: a PWAD with no levels"):
        resolve_level(str(empty))


def _square(x0, y0, x1, y1, floor, ceil, shared=(), blocking=False):
    pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    lines = tuple(Line(*pts[i], *pts[(i + 1) % 4], blocking) for i in range(4))
    return Sector(floor, ceil, lines + tuple(shared))


def test_level_with_no_blocking_lines(tmp_path):
    # two sectors whose every line is two-sided (each line listed by both) with a small step: nothing is a wall
    a = _square(0, 0, 64, 64, 0, 128)
    b = Sector(8, 128, a.lines)
    ref = LevelRef("x.wad:MAP07", tmp_path / "x.wad", False, "MAP07")
    with pytest.raises(SourceDataError, match=r"x\.wad: level MAP07 has no blocking lines"):
        level_world(ref, [a, b], np.array([1.0, 1.0, 0.0]), "doom:x.wad:MAP07")


def test_start_outside_the_level(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(SourceDataError, match=r"freedoom2\.wad: level MAP01: start .* is outside the level"):
        _generate(out, "dataset.levels=[freedoom2.wad:MAP01]", "dataset.doom.start=[900.0,900.0,0.0]")
    _nothing_written(out)


def test_start_against_a_wall(tmp_path):
    # MAP01's player start is at (-192, -192) map units = (-6, -6) m; a one-sided wall bounds its room: walk west
    from esm_lit.doom import world as dw
    from esm_lit.doom.level import wall_distance_m, wall_lines

    sectors = dw.session(dw.level_ref("doom:freedoom2.wad:MAP01"), 160, 120).sectors()
    walls = wall_lines(sectors)
    x = -6.0
    while wall_distance_m(walls, np.array([x, -6.0])) > 0.1:
        x -= 0.05
    out = tmp_path / "out"
    with pytest.raises(SourceDataError, match=r"level MAP01: start .* m from a wall, under "
                                              r"dataset\.trajectory\.clearance"):
        _generate(out, "dataset.levels=[freedoom2.wad:MAP01]", f"dataset.doom.start=[{x},-6.0,0.0]")
    _nothing_written(out)


@pytest.mark.parametrize("extra, msg", [
    (["dataset.levels=[freedoom1.wad:E1M1]", "dataset.splits.train=[freedoom1.wad:E1M1]"],
     r"dataset\.splits\.train: freedoom1\.wad:E1M1 is fixed in the test split \(freedoom1\.wad is held out"),
    (["dataset.levels=[freedoom1.wad:E1M1,freedoom2.wad:MAP01]"],
     r"held-out freedoom1\.wad levels \(freedoom1\.wad:E1M1\) must be a dataset of their own"),
    (["dataset.levels=[freedoom1.wad:E1M1]", "dataset.worlds=[maze1]"], r"not beside maze1"),
    (["dataset.levels=[freedoom2.wad:MAP25]", "dataset.splits.train=[freedoom2.wad:MAP25]"],
     r"freedoom2\.wad:MAP25 is fixed in the test split"),
    (["dataset.levels=[freedoom2.wad:MAP01]", "dataset.sensor.hfov_deg=60"], r"dataset\.sensor\.hfov_deg must be 90"),
    (["dataset.levels=[freedoom2.wad:MAP01]", "layout=twod3ds"], r"layout must be 'esm' with dataset\.levels"),
    (["dataset.levels=[freedoom2.wad:MAP01]", "dataset.doom.render_size=[100,100]"],
     r"dataset\.doom\.render_size: 100x100 is not a ViZDoom screen resolution"),
])
def test_bad_settings(tmp_path, extra, msg):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=msg):
        _generate(out, *extra)
    _nothing_written(out)
