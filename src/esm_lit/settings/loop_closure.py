"""Loop-closure settings (paper Sec. IV-B): the two gating masks, the threshold, sequence matching and the labels
of the loop-closure metrics. The authors' gates (authors_code.md 5.3) are written here once."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from esm_lit.settings._base import Settings, setting

#: the authors' closeness gate: d^2 < 10 m^2 on the positions
AUTHORS_RADIUS_M: float = math.sqrt(10.0)
#: "view_overlap" labels: a recalled step is the same view only when its true heading is within this of the query's
LABEL_HEADING_DEG: float = 45.0
#: the authors' recent-visit window, steps
AUTHORS_RECENT_WINDOW: int = 80
#: a recalled step within this many metres (true poses) is a correct loop closure (Figure 6's "match" labels)
LABEL_RADIUS_M: float = 1.0


@dataclass
class LoopClosureSettings(Settings):
    loop_closure: bool = setting(True, at_eval=True)                     # detect loop closures (needs a place net)
    radius_m: float = setting(AUTHORS_RADIUS_M, at_eval=True)            # closeness mask, metres (measured poses)
    recent_window: int = setting(AUTHORS_RECENT_WINDOW, at_eval=True)    # recent-visit exclusion window, steps
    alpha: float = setting(0.9, at_eval=True)                            # score threshold of a detection
    sequence_length: int = setting(1, at_eval=True)       # views compared per query (1: one view, the paper)
    sequence_step_m: float = setting(0.15, at_eval=True)  # progress between two views of a sequence, metres
    sequence_turn_m: float = setting(1.0, at_eval=True)   # progress per radian turned, metres
    label_radius_m: float = setting(LABEL_RADIUS_M, at_eval=True)  # lc_ap labels: a recall within this is correct
    place_cap: Optional[int] = setting(None, at_eval=True)  # steps kept per place cell of the store (None: all)

    def _check(self, prefix: str) -> None:
        for key in ("radius_m", "label_radius_m"):
            v = getattr(self, key)
            if not 0 < v < math.inf:
                raise ValueError(f"{prefix}{key}={v} must be a finite number > 0 metres")
        if self.place_cap is not None and (int(self.place_cap) != self.place_cap or self.place_cap < 1):
            raise ValueError(f"{prefix}place_cap={self.place_cap!r} must be an integer >= 1 or None")
        for key in ("alpha", "sequence_step_m", "sequence_turn_m"):  # alpha > 1: no detection at all
            if not math.isfinite(getattr(self, key)):
                raise ValueError(f"{prefix}{key}={getattr(self, key)} must be a finite number")
