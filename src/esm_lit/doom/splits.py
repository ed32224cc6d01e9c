"""The fixed splits of the Freedoom levels (docs/conventions.md, "Doom levels"):

* freedoom2.wad: MAP01-MAP20 train, MAP21-MAP24 val, MAP25-MAP32 test;
* freedoom1.wad: held out -- never used to train, tune or choose anything. Its levels are always in the test split,
  and a dataset that holds one holds nothing else (a separate held-out dataset, evaluated once at the end);
* any other WAD (ViZDoom scenarios, a user's file): train unless ``dataset.splits`` says otherwise.

A WAD counts as freedoom1/freedoom2 by its file name or by being a byte-identical copy of ViZDoom's file.
"""
from __future__ import annotations

import functools
import hashlib

from esm_lit.doom.wad import LevelRef, vizdoom_dir

HELDOUT_WAD = "freedoom1.wad"
SPLIT_WAD = "freedoom2.wad"
_RANGES = (("train", 1, 20), ("val", 21, 24), ("test", 25, 32))


@functools.lru_cache(maxsize=16)
def _sha256(path: str, size: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _is(ref: LevelRef, wad_name: str) -> bool:
    if ref.wad_name == wad_name:
        return True
    ref_file = vizdoom_dir() / wad_name
    try:
        size = ref.wad.stat().st_size
        if not ref_file.is_file() or size != ref_file.stat().st_size:
            return False
        return _sha256(str(ref.wad), size) == _sha256(str(ref_file), size)
    except OSError:
        return False


def is_heldout(ref: LevelRef) -> bool:
    """A level of freedoom1.wad (the held-out set)."""
    return _is(ref, HELDOUT_WAD)


def fixed_split(ref: LevelRef) -> str | None:
    """The fixed split of a Freedoom level ('train' | 'val' | 'test'), None for other WADs."""
    if is_heldout(ref):
        return "test"
    if _is(ref, SPLIT_WAD) and ref.level.startswith("MAP") and ref.level[3:].isdigit():
        n = int(ref.level[3:])
        for split, lo, hi in _RANGES:
            if lo <= n <= hi:
                return split
    return None


def level_split(ref: LevelRef, override: str | None) -> str:
    """The split of a level: the fixed one (an override that disagrees is a ValueError), else the override, else
    train."""
    fixed = fixed_split(ref)
    if fixed is not None:
        if override is not None and override != fixed:
            why = ("freedoom1.wad is held out: never used to train, tune or choose anything" if is_heldout(ref)
                   else "freedoom2 MAP01-20 train, MAP21-24 val, MAP25-32 test")
            raise ValueError(f"dataset.splits.{override}: {ref.label} is fixed in the {fixed} split ({why})")
        return fixed
    return override or "train"


def check_heldout_alone(refs: list[LevelRef], other_worlds: list[str] = ()) -> None:
    """ValueError when freedoom1 (held-out) levels share a dataset with any other level or world."""
    held = [r.label for r in refs if is_heldout(r)]
    other = [r.label for r in refs if not is_heldout(r)] + [str(w) for w in other_worlds]
    if held and other:
        raise ValueError(f"dataset.levels: the held-out freedoom1.wad levels ({', '.join(held[:3])}"
                         f"{', ...' if len(held) > 3 else ''}) must be a dataset of their own (dataset=vizdoom_heldout),"
                         f" not beside {', '.join(other[:3])}{', ...' if len(other) > 3 else ''}")

