"""Readers and converters for real (non-simulated) data into esm_lit episodes.

* ``authors``: the authors' released data (``Data/worldN/...`` + pose ``.mat`` / record ``.txt``).
* ``twod3ds``: 2D3DS-style folders (``area_N/data/{rgb,depth,pose}``) with sequence files.
* ``export_twod3ds``: write simulator episodes in the 2D3DS layout (the reader's round trip).
* ``depth_scan``: laser-like scans from depth images (height band, nearest obstacle per bearing bin).

docs/real_data.md describes the layouts and conventions.
"""
from esm_lit.realdata.io import SourceDataError

__all__ = ["SourceDataError"]
