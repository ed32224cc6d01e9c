"""Convert-once caching of real data into an esm_lit dataset root (``<out>/<split>/<episode_id>/`` + manifest).

Each episode is written atomically (episodes/format.py); a finished episode whose ``meta['source']['params']``
equals the requested conversion parameters is skipped, so a DataModule's ``prepare_data`` is cheap on re-runs and
an interrupted conversion resumes where it stopped.
"""
from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from esm_lit.episodes.format import Episode, EpisodeError, is_complete, read_meta, write_episode
from esm_lit.episodes.manifest import write_manifest

log = logging.getLogger(__name__)


@dataclass
class ConversionJob:
    """One episode to make: ``make()`` returns the Episode (its meta split/episode_id must match)."""

    split: str
    episode_id: str
    world: str
    make: Callable[[], Episode]


def _canon(params: dict[str, Any]) -> Any:
    return json.loads(json.dumps(params, sort_keys=True, default=str))


def episode_is_current(folder: Path, params: dict[str, Any]) -> bool:
    """True when ``folder`` holds a complete episode converted with exactly ``params``."""
    if not (folder / "meta.json").exists():
        return False
    try:
        meta = read_meta(folder)
    except EpisodeError:
        return False
    if meta.get("source", {}).get("params") != _canon(params):
        return False
    return is_complete(folder, verify=False)


def build_dataset(out_root: str | os.PathLike, jobs: list[ConversionJob], params: dict[str, Any],
                  source: str) -> Path:
    """Run the jobs that are not already done and (re)write ``<out_root>/manifest.json``. Returns out_root.

    params: the conversion parameters (JSON-able), stored in every episode's ``meta['source']['params']``.
    source: a short name recorded in the manifest (``"authors"``, ``"twod3ds"``).
    """
    out_root = Path(out_root)
    canon = _canon(params)
    splits: dict[str, list[str]] = {}
    worlds: dict[str, dict[str, str]] = {}
    for job in jobs:
        if job.world in worlds and worlds[job.world]["split"] != job.split:
            raise EpisodeError(f"{out_root}: world {job.world!r} is configured in two splits "
                               f"({worlds[job.world]['split']}, {job.split})")
        worlds[job.world] = {"split": job.split, "source": source}
        splits.setdefault(job.split, []).append(job.episode_id)
        folder = out_root / job.split / job.episode_id
        if episode_is_current(folder, params):
            log.info("%s: up to date, skipped", folder)
            continue
        ep = job.make()
        ep.meta.setdefault("source", {})["params"] = canon
        ep.meta["split"], ep.meta["episode_id"] = job.split, job.episode_id
        write_episode(ep, folder)
        log.info("%s: written (%d steps)", folder, ep.n_steps)
    write_manifest(out_root, {"splits": splits, "worlds": worlds, "source": source, "params": canon})
    return out_root
