"""The authors' released data as training windows: ``data=authors data.root=<release folder>``.

``prepare_data`` converts ``<root>/Data/world<N>`` (+ pose files) into esm_lit episodes under ``cache_dir``
(realdata/authors.py; atomic, finished episodes skipped), then batches are EpisodeWindowDataModule's: windows at
the authors' window starts (every 10 frames, 32 steps) with their accumulated maps as ``accum_map`` targets.
Maps are the "authors" preset by default (32 cells over 15.36 m).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from data_modules._realdata import ConvertedEpisodeDataModule
from esm_lit.realdata.authors import convert_authors_release

#: Maze worlds by split: trajectories of mazes 1-5 (worlds 1-15) train / val, loop-closure worlds 16-27 test.
#: World 15 shares its maze with worlds 1 and 14 (texture / lighting variants).
DEFAULT_WORLDS = {"train": list(range(1, 15)), "val": [15], "test": list(range(16, 28))}


class AuthorsDataModule(ConvertedEpisodeDataModule):
    """root: the release folder (holds Data/ and pose/ or record/); cache_dir: where episodes are written;
    worlds: {split: [world numbers]}; stored_image_size: (H, W) of the stored frames; map_size, map_extent_m: map
    geometry (extent <= 15.36 m, a multiple of 0.06 m); truncate: accept a release whose last windows are missing
    (the episode ends where the maps do; realdata.authors.read_authors_world). Other keyword arguments go to
    EpisodeWindowDataModule."""

    def __init__(self, root: str | None = None, cache_dir: str | None = None,
                 worlds: dict[str, list[int]] | None = None, stored_image_size: tuple[int, int] = (120, 160),
                 map_size: int = 32, map_extent_m: float = 15.36, truncate: bool = False, **kwargs: Any):
        super().__init__(root, cache_dir, DEFAULT_WORLDS if worlds is None else worlds, **kwargs)
        if not isinstance(truncate, bool):
            raise ValueError(f"data.truncate must be true or false, got {truncate!r}")
        self.stored_image_size = tuple(int(v) for v in stored_image_size)
        self.map_size, self.map_extent_m, self.truncate = int(map_size), float(map_extent_m), truncate

    def convert(self) -> Path:
        return convert_authors_release(self.source, self.cache_dir, self.source_splits,
                                       image_size=self.stored_image_size, map_size=self.map_size,
                                       map_extent_m=self.map_extent_m, truncate=self.truncate)
