"""One run of ``esm-lit generate`` on a composed config: plan the episodes, skip the current ones, write the rest
(in this process or a worker pool) under an flock on ``out_dir``, then the manifest, the 2D3DS splits file and the
previews. A full disk or a worker that cannot start ends the run as one GenerateError; finished episodes are kept
(the behaviour is described in cli.py, the ``--help`` text)."""
from __future__ import annotations

import errno
import sys
import time
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf
from tqdm import tqdm

from esm_lit.episodes.format import FORMAT_VERSION, dir_lock
from esm_lit.episodes.manifest import write_manifest
from esm_lit.episodes.preview import write_split_previews
from esm_lit.generation.checks import check_config
from esm_lit.generation.disk import check_free_space, remove_stale_temporaries
from esm_lit.generation.jobs import SPLITS, EpisodeJob, is_current, plan_jobs
from esm_lit.generation.settings import map_geometry, settings_hash
from esm_lit.generation.workers import GenerateError, run_job, run_pool
from esm_lit.realdata.twod3ds_layout import write_splits


def generate(cfg: Any) -> dict[str, Any]:
    """Run a composed, checked GenerateConfig. Returns {"generated": n, "skipped": n, "manifest": path, ...}."""
    check_config(cfg)
    jobs, worlds = plan_jobs(cfg)
    d = OmegaConf.to_container(cfg.dataset, resolve=True)
    shash = settings_hash(d)
    out = Path(str(cfg.out_dir))
    out.mkdir(parents=True, exist_ok=True)
    with dir_lock(out, blocking=False) as free:
        if not free:
            print(f"esm-lit generate: waiting for the other esm-lit generate writing {out}", file=sys.stderr)
    with dir_lock(out):
        return _generate_locked(cfg, jobs, worlds, d, shash, out)


def _generate_locked(cfg: Any, jobs: list[EpisodeJob], worlds: dict, d: dict, shash: str, out: Path) -> dict:
    stale = remove_stale_temporaries(out)
    twod3ds_out = str(cfg.out_dir) if cfg.layout == "twod3ds" else None
    todo = [j for j in jobs if not is_current(j, shash, worlds[j.world]["fingerprint"], twod3ds_out)]
    check_free_space(out, d, todo)
    t0 = time.perf_counter()
    args = [(j, d, int(cfg.batch_size), twod3ds_out) for j in todo]
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc="episodes", unit="ep",
               disable=not cfg.progress, file=sys.stderr)
    done = 0
    try:
        if cfg.workers > 1 and len(todo) > 1:
            done = run_pool(args, min(int(cfg.workers), len(todo)), bar)
        else:
            for a in args:
                run_job(a)
                done += 1
                bar.update(1)
    except (OSError, GenerateError) as e:
        done = getattr(e, "episodes_done", done)
        what = (f"{e.filename}: {e.strerror or e}" if isinstance(e, OSError) and e.filename
                else str(e).splitlines()[0] if str(e) else type(e).__name__)
        if isinstance(e, OSError) and e.errno == errno.ENOSPC:
            what = f"disk full: {what}"
        raise GenerateError(f"{what}; {done} of {len(todo)} episodes to write were finished and are kept "
                            f"(run the same command again to finish)") from None
    finally:
        bar.close()
    elapsed = time.perf_counter() - t0
    splits = {s: [j.episode_id for j in jobs if j.split == s] for s in SPLITS}
    splits = {s: ids for s, ids in splits.items() if ids}
    size, extent = map_geometry(cfg.dataset.maps)
    manifest = {
        "dataset": d["name"], "created_by": "esm-lit generate", "worlds": worlds, "splits": splits,
        "seed": d["seed"], "settings_hash": shash, "settings": d,
        "sensor": {"image_size": list(d["sensor"]["image_size"]), "hfov_deg": d["sensor"]["hfov_deg"],
                   "map_size": size, "map_extent_m": extent, "accum_window": d["maps"]["accum_window"]},
        "n_episodes": len(jobs), "n_steps": int(sum(j.steps for j in jobs)), "episode_format": FORMAT_VERSION,
    }
    path = write_manifest(cfg.out_dir, manifest)
    if twod3ds_out is not None:
        areas = {s: sorted({j.world_folder for j in jobs if j.split == s}) for s in splits}
        write_splits(cfg.out_dir, areas)
    previews = []
    if cfg.preview:
        previews = write_split_previews(cfg.out_dir)
    return {"generated": len(todo), "skipped": len(jobs) - len(todo), "manifest": str(path),
            "seconds": elapsed, "previews": [str(p) for p in previews], "stale_removed": [str(p) for p in stale]}
