"""The disk side of a run: refuse to start when the episodes cannot fit, and remove what a killed run left."""
from __future__ import annotations

import errno
import shutil
from pathlib import Path

from esm_lit.atomic import temp_files
from esm_lit.episodes.format import remove_stale
from esm_lit.episodes.manifest import MANIFEST
from esm_lit.generation.jobs import SPLITS, EpisodeJob
from esm_lit.generation.settings import map_geometry


def episode_bytes(d: dict, steps: int) -> int:
    """A lower bound of one episode's size on disk (frames, depth, local/accumulated/window maps, poses, scans)."""
    H, W = d["sensor"]["image_size"]
    m = d["maps"]
    n, _ = map_geometry(m)
    k, stride = int(m["accum_window"]), int(m["window_stride"])
    windows = len(range(0, steps - k + 1, stride)) if stride > 0 and steps >= k else 0
    b = steps * (H * W * 3 + 2 * n * n + 4 * 3 * 8) + windows * k * n * n
    if d["sensor"]["store_depth"]:
        b += steps * H * W * 2
    if d["laser"]["store_ranges"]:
        b += steps * int(d["laser"]["n_rays"]) * 4
    return b


def check_free_space(out: Path, d: dict, todo: list[EpisodeJob]) -> None:
    """OSError(ENOSPC) naming ``out`` when the disk cannot hold the lower bound of the episodes to write."""
    need = sum(episode_bytes(d, j.steps) for j in todo)
    free = shutil.disk_usage(out).free
    if need > free:
        raise OSError(errno.ENOSPC, f"not enough free disk space: the {len(todo)} episodes to write need at least "
                                    f"{need / 1e9:.2f} GB, {free / 1e9:.2f} GB free", str(out))


def remove_stale_temporaries(out: Path) -> list[Path]:
    """The temporary folders / files that an earlier, killed run left in ``out`` (its split folders, manifest)."""
    removed: list[Path] = []
    for split in SPLITS:
        removed += remove_stale(out / split)
    for p in temp_files(out / MANIFEST):
        p.unlink(missing_ok=True)
        removed.append(p)
    return removed
