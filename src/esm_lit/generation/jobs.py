"""The episodes of a dataset: one EpisodeJob per (world, index) with its seed, split and folder, in manifest
order, and whether an episode on disk is already current (same settings, same world)."""
from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from esm_lit.doom import world as doom_world
from esm_lit.doom.splits import check_heldout_alone
from esm_lit.episodes.format import is_complete, read_meta
from esm_lit.episodes.manifest import check_name
from esm_lit.generation.worlds import get_world, world_folder, world_split

SPLITS = ("train", "val", "test")


@dataclass(frozen=True)
class EpisodeJob:
    episode_id: str
    world: str
    split: str
    seed: int
    steps: int
    loop_closure: bool
    folder: str
    index: int = 0                 # episode index within its world (record rows, 2D3DS camera id)
    world_folder: str = ""         # filesystem-safe world name (2D3DS area folder)


def episode_seed(base: int, world: str, index: int) -> int:
    """Seed of episode ``index`` of ``world``: stable across runs, machines and worker counts."""
    return int(np.random.SeedSequence([base, zlib.crc32(world.encode()), index]).generate_state(1)[0])


def plan_jobs(cfg: Any) -> tuple[list[EpisodeJob], dict[str, dict]]:
    """All episodes of the dataset (in manifest order) and the manifest's world table. Resolves every world
    (unknown names fail here, before any work)."""
    d = cfg.dataset
    root = Path(str(cfg.out_dir))
    jobs: list[EpisodeJob] = []
    worlds: dict[str, dict] = {}
    overrides: dict[str, str] = {}
    folders: dict[str, str] = {}
    levels = [doom_world.world_name(x) for x in d.get("levels", [])]    # Doom levels: world names doom:<level>
    if levels:
        check_heldout_alone([doom_world.level_ref(n) for n in levels], list(d.worlds) + list(d.loop_closure_worlds))
    for split in SPLITS:
        for name in d.splits[split]:
            name = doom_world.world_name(name) if doom_world.world_name(name) in levels else name
            if name in overrides:
                raise ValueError(f"dataset.splits: world {name!r} is in two splits ({overrides[name]}, {split})")
            overrides[name] = split
    for name in overrides:
        if name not in list(d.worlds) + list(d.loop_closure_worlds) + levels:
            raise ValueError(f"dataset.splits: {name!r} is not in dataset.worlds, dataset.loop_closure_worlds or "
                             f"dataset.levels")
    for names, n_ep, steps, loop in ((list(d.worlds) + levels, d.episodes_per_world, d.steps, False),
                                     (d.loop_closure_worlds, d.loop_closure_episodes, d.loop_closure_steps, True)):
        for name in names:
            if name in worlds:
                raise ValueError(f"dataset.worlds: world {name!r} listed twice")
            doom = doom_world.is_doom(name)              # a Doom level's fixed split is checked before it loads
            split = world_split(name, overrides) if doom else None
            w = get_world(name, d)
            split = split or world_split(name, overrides)
            seeds = [episode_seed(d.seed, name, i) for i in range(n_ep)]
            worlds[name] = {"split": split, "kind": w.kind, "fingerprint": w.fingerprint(), "loop_closure": loop,
                            "episodes": n_ep, "steps": steps, "seeds": seeds}
            folder = world_folder(name)
            if folder in folders:
                raise ValueError(f"dataset.worlds: {name!r} and {folders[folder]!r} share the folder name "
                                 f"{folder!r}; rename one of them")
            folders[folder] = name
            for i, sd in enumerate(seeds):
                eid = check_name(f"{folder}-{i:03d}", "episode id of", f"dataset.worlds: {name!r}")
                jobs.append(EpisodeJob(eid, name, split, sd, int(steps), loop, str(root / split / eid), i, folder))
    return jobs, worlds


def is_current(job: EpisodeJob, shash: str, fingerprint: str, twod3ds_out: str | None) -> bool:
    """A complete episode made with these settings in this world (and, for layout=twod3ds, exported)."""
    if not is_complete(job.folder):
        return False
    try:
        meta = read_meta(job.folder)
    except Exception:
        return False
    src = meta.get("source", {})
    if src.get("settings_hash") != shash or meta.get("world", {}).get("fingerprint") != fingerprint:
        return False
    if twod3ds_out is None:
        return True
    seq = src.get("twod3ds_sequence")
    return seq is not None and (Path(twod3ds_out) / seq).is_file()
