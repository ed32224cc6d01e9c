"""The 2D3DS folder layout, shared by the reader (twod3ds.py) and the writer (export_twod3ds.py): file paths of
the three modalities, the depth encoding, and the tree that ``esm-lit generate layout=twod3ds`` writes::

    <out_dir>/twod3ds/<world>/data/{rgb,depth,pose}/camera_e<i>_<split>_frame_<j>_domain_*.{png,json}
    <out_dir>/twod3ds/<world>/sequences/<episode_id>.txt
    <out_dir>/twod3ds/splits.json      {split: [world folders]}, the ``splits`` of realdata.twod3ds.convert_twod3ds

One area per world (its folder name is the episode id's world part), one sequence per episode, so the 2D3DS reader
(``read_twod3ds_sequence`` / ``convert_twod3ds``) can be run round trip on simulator data. Light on purpose (no
image or simulator imports): the generator's parent process writes ``splits.json``.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from esm_lit.atomic import write_text_atomic

DEPTH_SCALE = 512.0          # PNG units per metre
DEPTH_MISSING = 65535
MODALITIES = {"rgb": "png", "depth": "png", "pose": "json"}
#: the folder of the 2D3DS tree under an ``esm-lit generate`` dataset root
FOLDER = "twod3ds"


def modality_path(area_dir: Path, stem: str, modality: str) -> Path:
    """``area_dir/data/<modality>/<stem>_domain_<modality>.<ext>``."""
    return area_dir / "data" / modality / f"{stem}_domain_{modality}.{MODALITIES[modality]}"


def area_dir(out_dir: str | os.PathLike, world_folder: str) -> Path:
    """The 2D3DS area folder of a world: ``<out_dir>/twod3ds/<world_folder>``."""
    return Path(out_dir) / FOLDER / world_folder


def write_splits(out_dir: str | os.PathLike, splits: dict[str, list[str]]) -> Path:
    """``<out_dir>/twod3ds/splits.json`` ({split: [world folders]}), written atomically. Returns its path."""
    path = Path(out_dir) / FOLDER / "splits.json"
    write_text_atomic(path, json.dumps(splits, indent=1, sort_keys=True))
    return path
