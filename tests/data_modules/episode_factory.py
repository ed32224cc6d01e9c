"""Small synthetic episode datasets in the real on-disk format (real files via esm_lit.episodes.write_episode).

Frames and maps are random (right dtypes and shapes); poses follow a circle of ``radius`` metres plus noise, so
there are revisits (triplet positives) and far-apart views (negatives).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from esm_lit.episodes import Episode, write_episode, write_manifest
from esm_lit.episodes import format as fmt
from esm_lit.geometry import deltas_from_poses, integrate

DEFAULT_WORLDS = {"maze1": "train", "maze2": "train", "maze3": "val", "maze4": "test"}


def make_episode(eid: str, world: str, split: str, T: int = 40, n: int = 8, img: int = 16, k: int = 8,
                 stride: int = 4, radius: float = 2.0, digits: bool = False, seed: int = 0,
                 windows: bool = True, global_map: bool = True) -> Episode:
    rng = np.random.default_rng(seed)
    phi = np.linspace(0, 4 * np.pi, T)  # two laps: every place is seen twice
    pose = np.stack([radius * np.cos(phi), radius * np.sin(phi), phi + np.pi / 2], axis=1)
    pose[:, :2] += rng.normal(scale=0.02, size=(T, 2))
    delta = deltas_from_poses(pose)
    delta_measured = delta * 1.1
    delta_measured[0] = 0
    arrays = {
        "frames": rng.integers(0, 256, (T, img, img, 3), dtype=np.uint8),
        "pose": pose, "delta": delta, "delta_measured": delta_measured,
        "pose_measured": integrate(delta_measured[1:], pose[0]) if T > 1 else pose.copy(),
        "local_map": rng.integers(0, 256, (T, n, n), dtype=np.uint8),
        "accum_map": rng.integers(0, 256, (T, n, n), dtype=np.uint8),
        "place_label": (np.floor(phi / (np.pi / 2)) % 4).astype(np.int16) if digits else np.full(T, -1, np.int16),
    }
    if T > 1:
        arrays["pose_measured"] = np.concatenate([pose[:1], arrays["pose_measured"]])
    if windows:
        starts = np.arange(0, T - k + 1, stride, dtype=np.int32)
        arrays["window_starts"] = starts
        arrays["window_accum"] = rng.integers(0, 256, (starts.size, k, n, n), dtype=np.uint8)
    meta = {"episode_id": eid, "world": {"name": world}, "split": split,
            "sensor": {"image_size": [img, img], "hfov_deg": 90, "map_size": n, "map_extent_m": 7.68,
                       "accum_window": k}}
    if global_map:
        arrays["global_free"] = rng.integers(0, 256, (20, 24), dtype=np.uint8)
        meta["global_map"] = {"origin": [-3.0, 3.0], "cell_m": 0.3}
    return Episode(arrays, meta)


def write_dataset(root: Path, worlds: dict[str, str] | None = None, episodes_per_world: int = 1,
                  **kwargs) -> Path:
    """Write ``<root>/manifest.json`` and one folder per episode; returns root."""
    worlds = dict(DEFAULT_WORLDS if worlds is None else worlds)
    splits: dict[str, list[str]] = {}
    seed = 0
    for world, split in worlds.items():
        for j in range(episodes_per_world):
            eid = f"{world}_ep{j}"
            write_episode(make_episode(eid, world, split, seed=seed, **kwargs), root / split / eid)
            splits.setdefault(split, []).append(eid)
            seed += 1
    write_manifest(root, {"splits": splits, "worlds": {w: {"split": s} for w, s in worlds.items()}})
    return root


def edit_meta(folder: Path, edit) -> None:
    """Apply ``edit(meta)`` to an episode's meta.json in place (to make a malformed episode)."""
    meta = json.loads((folder / "meta.json").read_text())
    edit(meta)
    (folder / "meta.json").write_text(json.dumps(meta))


def rewrite_array(folder: Path, name: str, a: np.ndarray) -> None:
    """Replace one array and its meta.json entry consistently (a valid checksum): what a buggy writer makes."""
    np.save(folder / f"{name}.npy", a, allow_pickle=False)
    edit_meta(folder, lambda m: m["arrays"].__setitem__(
        name, {"dtype": str(a.dtype), "shape": list(a.shape), "crc32": fmt._crc(a)}))
