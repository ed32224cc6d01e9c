"""``corrector: none``: the map and the pose are never corrected (the paper's HDU+BVU rows, ESMNs without one)."""
from __future__ import annotations

from esm_lit.runtime.corrections.base import Correction


class NoCorrection(Correction):
    """Nothing to observe, nothing to correct."""

    name = "none"
