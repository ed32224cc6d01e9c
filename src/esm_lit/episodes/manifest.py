"""The dataset manifest: ``<root>/manifest.json`` lists worlds, splits, episodes and the generation settings.

Layout of a dataset root::

    <root>/manifest.json
    <root>/<split>/<episode_id>/{meta.json, frames.npy, ...}   (see episodes/format.py)

A world belongs to exactly one split; ``check_splits`` enforces it. Split names and episode ids are single folder
names (no ``/``, ``..``, absolute paths or leading ``.``), every id appears once in the whole manifest, and
``episode_dirs`` refuses an episode folder that resolves outside the dataset root (a symlink out of it).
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
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise EpisodeError(f"{path}: not valid JSON ({e})") from None
    except (IsADirectoryError, NotADirectoryError, PermissionError) as e:
        raise EpisodeError(f"{path}: unreadable ({e.strerror})") from None
    if not isinstance(m, dict):
        raise EpisodeError(f"{path}: not a JSON object")
    if m.get("format_version") != FORMAT_VERSION:
        raise EpisodeError(f"{path}: format_version {m.get('format_version')!r}, expected {FORMAT_VERSION}")
    check_splits(m, where=str(path))
    return m


def check_name(name: Any, what: str, where: str) -> str:
    """``name`` as one plain folder name (not hidden: ``.tmp-``/``.old-`` are write_episode's; no ``/`` or ``\\``,
    so no ``..`` or absolute path); EpisodeError naming ``where`` and the entry otherwise."""
    if (not isinstance(name, str) or not name or name.startswith(".") or "/" in name or "\\" in name
            or name != name.strip() or not name.isprintable() or len(name.encode()) > 255):
        raise EpisodeError(f"{where}: {what} {name!r} is not a plain folder name (it must not start with '.' or "
                           f"hold '/' or '\\', so no '..' or absolute path)")
    return name


def check_splits(manifest: dict[str, Any], where: str = MANIFEST) -> None:
    """Every world in one split only, every split a list of unique, plain-folder-name episode ids."""
    if not isinstance(manifest, dict):
        raise EpisodeError(f"{where}: not a JSON object")
    if not isinstance(manifest.get("splits"), dict) or not isinstance(manifest.get("worlds"), dict):
        raise EpisodeError(f"{where}: manifest needs 'splits' and 'worlds' tables")
    seen_ids: dict[str, str] = {}
    for split, ids in manifest["splits"].items():
        check_name(split, "split", where)
        if not isinstance(ids, list):
            raise EpisodeError(f"{where}: splits.{split} must be a list of episode ids, got {type(ids).__name__}")
        for eid in ids:
            check_name(eid, f"episode id in splits.{split}:", where)
            if eid in seen_ids:
                raise EpisodeError(f"{where}: episode id {eid!r} is listed twice (splits.{seen_ids[eid]} and "
                                   f"splits.{split})")
            seen_ids[eid] = split
    seen: dict[str, str] = {}
    for name, info in manifest["worlds"].items():
        split = info.get("split") if isinstance(info, dict) else None
        if not isinstance(split, str):
            raise EpisodeError(f"{where}: world {name!r} has no split")
        if name in seen and seen[name] != split:
            raise EpisodeError(f"{where}: world {name!r} is in two splits ({seen[name]}, {split})")
        seen[name] = split


def episode_dirs(root: str | os.PathLike, split: str) -> list[Path]:
    """Episode folders of one split, in manifest order; EpisodeError if the split is unknown, a folder missing or
    resolving outside ``root``."""
    root = Path(root)
    m = read_manifest(root)
    if split not in m["splits"]:
        raise EpisodeError(f"{root / MANIFEST}: no split {split!r} (has {sorted(m['splits'])})")
    real = root.resolve()
    out = []
    for eid in m["splits"][split]:
        p = root / split / eid
        rp = p.resolve()
        if not rp.is_relative_to(real):
            raise EpisodeError(f"{p}: episode {eid!r} of split {split!r} resolves to {rp}, outside the dataset "
                               f"folder {real} (a symlink out of the dataset?)")
        if not (p / "meta.json").exists():
            raise EpisodeError(f"{p}: listed in the manifest but missing")
        out.append(p)
    return out
