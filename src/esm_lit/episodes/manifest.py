"""The dataset manifest: ``<root>/manifest.json`` lists worlds, splits, episodes and the generation settings.

Layout of a dataset root::

    <root>/manifest.json
    <root>/<split>/<episode_id>/{meta.json, frames.npy, ...}   (see episodes/format.py)

A world belongs to exactly one split; ``check_splits`` enforces it.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from esm_lit.episodes.format import FORMAT_VERSION, EpisodeError, _write_json_atomic

MANIFEST = "manifest.json"


def write_manifest(root: str | os.PathLike, manifest: dict[str, Any]) -> Path:
    """Write the manifest atomically. Required keys: ``splits`` ({split: [episode_id, ...]}) and ``worlds``
    ({world name: {"split": ..., ...}}). Adds ``format_version``."""
    root = Path(root)
    check_splits(manifest, where=str(root / MANIFEST))
    m = dict(manifest)
    m["format_version"] = FORMAT_VERSION
    root.mkdir(parents=True, exist_ok=True)
    _write_json_atomic(root / MANIFEST, m)
    return root / MANIFEST


def read_manifest(root: str | os.PathLike) -> dict[str, Any]:
    """Read and check ``<root>/manifest.json``; EpisodeError naming the file on problems."""
    path = Path(root) / MANIFEST
    try:
        with open(path) as f:
            m = json.load(f)
    except FileNotFoundError:
        raise EpisodeError(f"{path}: no manifest (is {root} a dataset folder made by `esm-lit generate`?)") from None
    except json.JSONDecodeError as e:
        raise EpisodeError(f"{path}: not valid JSON ({e})") from None
    if m.get("format_version") != FORMAT_VERSION:
        raise EpisodeError(f"{path}: format_version {m.get('format_version')!r}, expected {FORMAT_VERSION}")
    check_splits(m, where=str(path))
    return m


def check_splits(manifest: dict[str, Any], where: str = MANIFEST) -> None:
    """Every world in one split only, every split a list of episode ids."""
    if not isinstance(manifest.get("splits"), dict) or not isinstance(manifest.get("worlds"), dict):
        raise EpisodeError(f"{where}: manifest needs 'splits' and 'worlds' tables")
    seen: dict[str, str] = {}
    for name, info in manifest["worlds"].items():
        split = info.get("split") if isinstance(info, dict) else None
        if split is None:
            raise EpisodeError(f"{where}: world {name!r} has no split")
        if name in seen and seen[name] != split:
            raise EpisodeError(f"{where}: world {name!r} is in two splits ({seen[name]}, {split})")
        seen[name] = split


def episode_dirs(root: str | os.PathLike, split: str) -> list[Path]:
    """Episode folders of one split, in manifest order; EpisodeError if the split is unknown or a folder missing."""
    root = Path(root)
    m = read_manifest(root)
    if split not in m["splits"]:
        raise EpisodeError(f"{root / MANIFEST}: no split {split!r} (has {sorted(m['splits'])})")
    out = []
    for eid in m["splits"][split]:
        p = root / split / eid
        if not (p / "meta.json").exists():
            raise EpisodeError(f"{p}: listed in the manifest but missing")
        out.append(p)
    return out
