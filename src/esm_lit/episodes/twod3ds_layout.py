"""``esm-lit generate layout=twod3ds``: each simulator episode also written in the 2D3DS folder layout.

    <out_dir>/twod3ds/<world>/data/{rgb,depth,pose}/camera_e<i>_<split>_frame_<j>_domain_*.{png,json}
    <out_dir>/twod3ds/<world>/sequences/<episode_id>.txt
    <out_dir>/twod3ds/splits.json      {split: [world folders]}, the ``splits`` of realdata.convert_twod3ds

One area per world (its folder name is the episode id's world part), one sequence per episode, so the 2D3DS reader
(``realdata.twod3ds.read_twod3ds_sequence`` / ``convert_twod3ds``) can be run round trip on simulator data. Frames
and depth are the episode's own renders (``dataset.sensor.image_size``); the camera is level at
``camera_height`` (realdata/export_twod3ds.py). The sequence file is written last: its presence marks the export
complete.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

FOLDER = "twod3ds"


def area_dir(out_dir: str | os.PathLike, world_folder: str) -> Path:
    """The 2D3DS area folder of a world: ``<out_dir>/twod3ds/<world_folder>``."""
    return Path(out_dir) / FOLDER / world_folder


def sequence_path(out_dir: str | os.PathLike, world_folder: str, episode_id: str) -> Path:
    return area_dir(out_dir, world_folder) / "sequences" / f"{episode_id}.txt"


def export_episode(out_dir: str | os.PathLike, world_folder: str, episode_id: str, index: int, split: str,
                   rgb: np.ndarray, depth: np.ndarray, poses: np.ndarray, intrinsics: tuple[float, float, float],
                   hfov_deg: float, camera_height: float) -> Path:
    """Write one episode's frames (rgb uint8 (T, H, W, 3), depth metres (T, H, W), poses (T, 3)) with the
    renderer's ``intrinsics`` (f, cx, cy) pixels. Returns the sequence file."""
    from esm_lit.realdata.export_twod3ds import write_twod3ds_trajectory
    f, cx, cy = intrinsics
    K = np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])
    return write_twod3ds_trajectory(area_dir(out_dir, world_folder), episode_id, rgb, depth, poses, K,
                                    math.radians(hfov_deg), camera_height, camera_uuid=f"e{index:03d}", room=split)


def write_splits(out_dir: str | os.PathLike, splits: dict[str, list[str]]) -> Path:
    """``<out_dir>/twod3ds/splits.json`` ({split: [world folders]}), written atomically. Returns its path."""
    from esm_lit.atomic import write_text_atomic
    path = Path(out_dir) / FOLDER / "splits.json"
    write_text_atomic(path, json.dumps(splits, indent=1, sort_keys=True))
    return path
