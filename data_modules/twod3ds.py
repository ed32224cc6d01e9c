"""2D3DS-style trajectories as training windows: ``data=twod3ds data.root=<folder with area_N/>``.

``prepare_data`` converts every ``<root>/<area>/sequences/*.txt`` trajectory, or, in an area without sequence
files (2D3DS as published), every camera location's images in frame-index order, into an esm_lit episode under
``cache_dir`` (realdata/twod3ds.py: SE(2) poses from camera_rt_matrix, per-image intrinsics, GT maps from
depth-derived scans; atomic, finished episodes skipped); batches are EpisodeWindowDataModule's. Splits as the
paper: areas 1, 2, 3, 4, 6 train, area 5 test (2D3DS ships it as area_5a and area_5b), no validation split.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from data_modules._realdata import ConvertedEpisodeDataModule
from esm_lit.realdata.twod3ds import convert_twod3ds

DEFAULT_AREAS = {"train": ["area_1", "area_2", "area_3", "area_4", "area_6"], "test": ["area_5a", "area_5b"]}


class TwoD3DSDataModule(ConvertedEpisodeDataModule):
    """root: folder holding the area folders; cache_dir: where episodes are written; areas: {split: [area folder
    names]}; stored_image_size (H, W); map_size, map_extent_m: map geometry; accum_window: steps of accum_map and
    of the fixed windows; window_stride: a fixed window starts every this many steps; band_m: obstacle heights
    relative to the camera (m); n_rays, max_range: the depth-derived scan. Others go to EpisodeWindowDataModule."""

    def __init__(self, root: str | None = None, cache_dir: str | None = None,
                 areas: dict[str, list[str]] | None = None, stored_image_size: tuple[int, int] = (120, 160),
                 map_size: int = 32, map_extent_m: float = 7.68, accum_window: int = 32, window_stride: int = 10,
                 band_m: tuple[float, float] = (-1.0, 0.3), n_rays: int = 181, max_range: float = 8.0,
                 **kwargs: Any):
        super().__init__(root, cache_dir, DEFAULT_AREAS if areas is None else areas, **kwargs)
        self.params = {"image_size": [int(v) for v in stored_image_size], "map_size": int(map_size),
                       "map_extent_m": float(map_extent_m), "accum_window": int(accum_window),
                       "window_stride": int(window_stride), "band_m": [float(v) for v in band_m],
                       "n_rays": int(n_rays), "max_range": float(max_range)}

    def convert(self) -> Path:
        return convert_twod3ds(self.source, self.cache_dir, self.source_splits, **self.params)
