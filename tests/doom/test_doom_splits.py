"""The fixed Doom splits: freedoom2 MAP01-20 train, MAP21-24 val, MAP25-32 test; freedoom1 held out (always test,
even as a renamed copy); other WADs train unless overridden."""
from __future__ import annotations

import shutil

import pytest

from esm_lit.doom.splits import (
    check_heldout_alone,
    fixed_split,
    is_heldout,
    level_split,
)
from esm_lit.doom.wad import level_names, resolve_level, vizdoom_dir


def test_freedoom2_ranges():
    got = {lv: fixed_split(resolve_level(f"freedoom2.wad:{lv}")) for lv in level_names(vizdoom_dir() / "freedoom2.wad")}
    assert len(got) == 32
    assert [lv for lv, s in got.items() if s == "train"] == [f"MAP{i:02d}" for i in range(1, 21)]
    assert [lv for lv, s in got.items() if s == "val"] == [f"MAP{i:02d}" for i in range(21, 25)]
    assert [lv for lv, s in got.items() if s == "test"] == [f"MAP{i:02d}" for i in range(25, 33)]


def test_freedoom1_is_held_out_even_renamed(tmp_path):
    copy = tmp_path / "mywad.wad"
    shutil.copyfile(vizdoom_dir() / "freedoom1.wad", copy)
    for spec in ("freedoom1.wad:E3M2", f"{copy}:E3M2"):
        ref = resolve_level(spec)
        assert is_heldout(ref) and level_split(ref, None) == "test"
        for split in ("train", "val"):
            with pytest.raises(ValueError, match="held out"):
                level_split(ref, split)
        with pytest.raises(ValueError, match="must be a dataset of their own"):
            check_heldout_alone([ref, resolve_level("freedoom2.wad:MAP01")])
    check_heldout_alone([resolve_level("freedoom1.wad:E1M1"), resolve_level("freedoom1.wad:E4M9")])


def test_other_wads_follow_overrides():
    ref = resolve_level("my_way_home")
    assert fixed_split(ref) is None and level_split(ref, None) == "train" and level_split(ref, "val") == "val"
