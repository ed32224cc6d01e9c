"""Sequence matching for loop closure: compare the last metres of travel, not one view.

A single view recalls a place only as well as one 90-degree glimpse can; a wrong place that happens to look alike
scores as high as a true revisit. Sequence matching (SeqSLAM, Milford & Wyeth, ICRA 2012) scores a pair of steps
(a, b) by the mean similarity of the views taken at the same *progress* before each, so a revisit along the same
route agrees over the whole stretch while a chance look-alike does not.

Progress is measured from the (noisy) egomotion, so the alignment does not assume equal speeds:
``p_t = sum_{s <= t} |(dx_s, dy_s)| + turn_m * |dtheta_s|`` metres (a radian turned in place counts ``turn_m``
metres, the views change while turning). For offsets ``j = 0 .. length - 1`` the frame ``b_j`` is the latest frame
``i <= b`` with ``p_i <= p_b - j * step_m`` (frame 0 when there is none), and

    seq_sim[a, b] = mean_j sim[a_j, b_j]

Only frames up to the query step are used: the online ``LoopClosureDetector(sequence=...)`` and the offline
``sequence_similarity`` give the same scores (tests/runtime/test_sequence_matching.py). ``length = 1`` is the
paper's single-view comparison.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

_TOL_M = 1e-9  # rounding slack of cumulative sums: equal steps align exactly

@dataclass(frozen=True)
class SequenceSpec:
    """length: views per sequence (1, the default, = the single view of the paper); step_m: progress between two
    views, metres; turn_m: metres of progress per radian turned. ``evaluate fig6`` uses 20 views 0.15 m apart at
    1 m per radian, chosen on the maze5 validation episodes (docs/notes/2026-12-sequence-matching.md)."""

    length: int = 1
    step_m: float = 0.15
    turn_m: float = 1.0

    def __post_init__(self) -> None:
        if int(self.length) != self.length or self.length < 1:
            raise ValueError(f"sequence length must be an integer >= 1 (views), got {self.length!r}")
        if not self.step_m > 0:
            raise ValueError(f"sequence step_m must be > 0 metres, got {self.step_m!r}")
        if not self.turn_m >= 0:
            raise ValueError(f"sequence turn_m must be >= 0 metres per radian, got {self.turn_m!r}")

    @classmethod
    def from_keys(cls, sequence_length, sequence_step_m, sequence_turn_m) -> "SequenceSpec":
        """From the ``sequence_length`` / ``sequence_step_m`` / ``sequence_turn_m`` config keys (ESMN, Table I,
        Figure 6); ValueError naming them when one is invalid."""
        try:
            return cls(int(sequence_length), float(sequence_step_m), float(sequence_turn_m))
        except (TypeError, ValueError) as e:
            raise ValueError(f"sequence_length / sequence_step_m / sequence_turn_m: {e}") from None

    @property
    def enabled(self) -> bool:
        return self.length > 1

    def to_dict(self) -> dict:
        return asdict(self)


def progress_increment(delta: np.ndarray, turn_m: float) -> np.ndarray:
    """Progress of each step: delta (..., 3) measured egomotion (dx, dy in metres, dtheta in radians, agent frame)
    -> (...,) metres, ``hypot(dx, dy) + turn_m * |dtheta|``."""
    delta = np.asarray(delta, dtype=np.float64)
    if delta.shape[-1] < 3:
        raise ValueError(f"egomotion must be (..., 3) (dx, dy, dtheta), got shape {delta.shape}")
    return np.hypot(delta[..., 0], delta[..., 1]) + float(turn_m) * np.abs(delta[..., 2])


def progress(delta: np.ndarray, turn_m: float) -> np.ndarray:
    """(T,) cumulative progress (metres, non-decreasing) of an episode's measured egomotion (T, 3)."""
    return np.cumsum(progress_increment(delta, turn_m))


def offset_frames(p: np.ndarray, steps: np.ndarray, spec: SequenceSpec) -> np.ndarray:
    """(length, len(steps)) int64: row j holds, for every step b in ``steps``, the latest frame i <= b with
    ``p[i] <= p[b] - j * step_m`` (up to 1e-9 m; 0 when none). p: (N,) non-decreasing progress of frames 0..N-1."""
    p = np.asarray(p, dtype=np.float64)
    steps = np.asarray(steps, dtype=np.int64)
    back = np.arange(spec.length, dtype=np.float64)[:, None] * spec.step_m
    i = np.searchsorted(p, p[steps][None, :] - back + _TOL_M, side="right") - 1
    return np.clip(np.minimum(i, steps[None, :]), 0, None)


def sequence_similarity(sim: np.ndarray, p: np.ndarray, spec: SequenceSpec) -> np.ndarray:
    """(T, T) sequence similarity of a whole episode: sim (T, T) with ``sim[a, b]`` between memory frame a and
    query frame b; p (T,) progress (``progress``). ``spec.length == 1`` returns ``sim`` itself."""
    sim = np.asarray(sim, dtype=np.float64)
    T = sim.shape[0]
    if sim.shape != (T, T) or np.shape(p) != (T,):
        raise ValueError(f"sim must be (T, T) and progress (T,); got {sim.shape}, {np.shape(p)}")
    if not spec.enabled:
        return sim
    idx = offset_frames(p, np.arange(T), spec)
    out = np.zeros_like(sim)
    for row in idx:
        out += sim[np.ix_(row, row)]
    return out / spec.length
