"""One training set from several dataset folders (the simulator's and Doom's): ``combine_roots(out, roots)``.

Every episode of every root is hard-linked (copied where links fail) into ``<out>/<split>/<episode_id>/`` and the
manifests are merged (worlds and split lists concatenated), so any DataModule reads the mix as one ``data.root``.
The roots must share the map geometry (``sensor.map_size``, ``sensor.map_extent_m``) and have distinct episode ids
and world names; ValueError naming the root otherwise, before anything is written.

Command line (the reproduce stage ``combine_sim_doom`` runs it):
``python -m esm_lit.reproduce.doom_data out_dir=PATH roots=PATH,PATH``.
"""
from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path
from typing import Any

from esm_lit.episodes import episode_dirs
from esm_lit.episodes.manifest import read_manifest, write_manifest

GEOMETRY_KEYS = ("map_size", "map_extent_m")


def _link_tree(src: Path, dst: Path) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for f in src.iterdir():
        if f.is_file():
            target = dst / f.name
            if target.exists():
                target.unlink()
            try:
                os.link(f, target)
            except OSError:
                shutil.copy2(f, target)


def combine_roots(out: str | os.PathLike, roots: list[str | os.PathLike]) -> Path:
    """Write ``out`` (a dataset folder) holding every episode of ``roots``; returns ``out``."""
    out, roots = Path(out), [Path(r) for r in roots]
    if len(roots) < 2:
        raise ValueError(f"roots: give at least two dataset folders, got {[str(r) for r in roots]}")
    if any(r.resolve() == out.resolve() for r in roots):
        raise ValueError(f"out_dir={out} is one of the roots")
    manifests = [read_manifest(r) for r in roots]  # EpisodeError naming a missing/bad manifest
    sensor0 = manifests[0].get("sensor", {})
    worlds: dict[str, Any] = {}
    splits: dict[str, list[str]] = {}
    seen: dict[str, Path] = {}
    for r, m in zip(roots, manifests):
        sensor = m.get("sensor", {})
        bad = [k for k in GEOMETRY_KEYS if sensor.get(k) != sensor0.get(k)]
        if bad:
            raise ValueError(f"{r}: sensor {bad} = {[sensor.get(k) for k in bad]} differ from {roots[0]}'s "
                             f"{[sensor0.get(k) for k in bad]}; maps of one training set must share their geometry")
        for name, w in m["worlds"].items():
            if name in worlds:
                raise ValueError(f"{r}: world {name!r} is also in an earlier root")
            worlds[name] = w
        for split, ids in m["splits"].items():
            for eid in ids:
                if eid in seen:
                    raise ValueError(f"{r}: episode id {eid!r} is also in {seen[eid]}")
                seen[eid] = r
            splits.setdefault(split, []).extend(ids)
    for r, m in zip(roots, manifests):
        for split in m["splits"]:
            for folder in episode_dirs(r, split):
                _link_tree(folder, out / split / folder.name)
    write_manifest(out, {"created_by": "esm_lit.reproduce.doom_data", "dataset": "+".join(
        str(m.get("dataset")) for m in manifests), "roots": [str(r) for r in roots], "sensor": sensor0,
        "n_episodes": sum(len(v) for v in splits.values()), "splits": splits, "worlds": worlds})
    return out


def main(argv: list[str]) -> int:
    """``out_dir=PATH roots=A,B[,...]``; exit code 2 with one line naming the problem."""
    kw = dict(a.split("=", 1) for a in argv if "=" in a)
    unknown = sorted(set(kw) - {"out_dir", "roots"}) + [a for a in argv if "=" not in a]
    try:
        if unknown or "out_dir" not in kw or "roots" not in kw:
            raise ValueError(f"usage: out_dir=PATH roots=A,B (got {argv})")
        combine_roots(kw["out_dir"], [r for r in kw["roots"].strip("[]").split(",") if r])
    except (ValueError, OSError) as e:
        print(f"doom_data: {e}", file=sys.stderr)
        return 2
    print(f"doom_data: combined {kw['roots']} into {kw['out_dir']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
