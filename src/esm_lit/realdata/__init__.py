"""Readers and converters for real (non-simulated) data into esm_lit episodes.

* ``authors``: the authors' released data (``Data/worldN/...`` + pose ``.mat`` / record ``.txt``).
* ``twod3ds``: 2D3DS folders (``area_N/data/{rgb,depth,pose}``): sequence files, or one trajectory per camera.
* ``twod3ds_layout``: the 2D3DS paths and depth encoding the reader and the writer share.
* ``export_twod3ds``: write simulator episodes in the 2D3DS layout (the reader's round trip, and
  ``esm-lit generate layout=twod3ds``).
* ``record_episode``: a record file replayed in a simulator World, with laser ground truth.
* ``depth_scan``: laser-like scans from depth images (height band, nearest obstacle per bearing bin).

docs/real_data.md describes the layouts and conventions. realdata builds on sim/ and episodes/, never the
reverse; ``SourceDataError`` lives below both (esm_lit/source_data.py).
"""
from esm_lit.source_data import SourceDataError

__all__ = ["SourceDataError"]
