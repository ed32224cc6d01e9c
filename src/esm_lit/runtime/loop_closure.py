"""Loop-closure detection: a store of place descriptors of earlier steps, two gating masks and a threshold.

Plain torch (no Lightning): used by ``ESMNSystem``, ``ESMNStream`` and the Figure-6 evaluation alike.

At step ``b`` the current descriptor is compared with the stored descriptors of the earlier steps ``a`` that pass
both masks of the paper (Sec. IV-B):

* **closeness**: the (measured) position of ``a`` lies within ``radius_m`` metres of the current position
  (the authors gate with ``d^2 < 10 m^2``, i.e. 3.162 m);
* **recency**: ``a`` is at least ``recent_window`` steps older than ``b`` (the authors exclude the last 80 frames).

``score(b) = max over admissible a of similarity(a, b)`` (0 when nothing is admissible); a loop closure is reported
when ``score >= alpha``. Similarities come from a describer (``baselines/place_describers.py``) and lie in [0, 1]. With a
``SequenceSpec`` (``sequence_matching.py``) the similarity of a pair is the mean over the views taken at the same
progress before each (the steps' measured egomotion is then needed).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from esm_lit.metrics.loop_closure_scores import admissible_pairs
from esm_lit.runtime.sequence_matching import SequenceSpec, offset_frames, progress_increment
# the authors' gates (authors_code.md 5.3) and Figure 6's label radius are settings (esm_lit.settings.loop_closure)
from esm_lit.settings.loop_closure import AUTHORS_RADIUS_M, AUTHORS_RECENT_WINDOW, LABEL_RADIUS_M

Similarity = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class LoopClosureMatch:
    """A detected loop closure: the current ``step`` recognised the earlier step ``match`` with ``score``."""

    step: int
    match: int
    score: float


def admissible_mask(t: int, positions: torch.Tensor, current: torch.Tensor, radius_m: float | None,
                    recent_window: int) -> torch.Tensor:
    """Both gating masks for query step ``t`` against memory steps ``0..M-1`` (``M = len(positions)``).

    positions: (M, 2) metres of the stored steps; current: (2,) metres. ``radius_m=None`` disables the closeness
    gate (the authors' pixel-wise baseline). Returns a bool (M,) mask.
    """
    m = positions.shape[0]
    steps = torch.arange(m, device=positions.device)
    mask = steps <= (t - recent_window)
    if radius_m is not None:
        d2 = ((positions - current.reshape(1, 2)) ** 2).sum(-1)
        mask &= d2 < radius_m ** 2
    return mask


def best_matches(similarity: np.ndarray | torch.Tensor, positions: np.ndarray | torch.Tensor,
                 radius_m: float | None = AUTHORS_RADIUS_M,
                 recent_window: int = AUTHORS_RECENT_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Offline form of ``LoopClosureDetector`` over a whole episode (masks from ``metrics.admissible_pairs``).

    similarity: (T, T) with ``similarity[a, b]`` between memory step a and query step b, in [0, 1].
    positions: (T, 2) metres. Returns ``scores`` (T,) float64 (0 where nothing is admissible) and ``matches``
    (T,) int64 (the best admissible a, -1 where none).
    """
    s = torch.as_tensor(np.asarray(similarity, dtype=np.float64)) if not isinstance(similarity, torch.Tensor) \
        else similarity.double().cpu()
    p = torch.as_tensor(np.array(positions, dtype=np.float64)) if not isinstance(positions, torch.Tensor) \
        else positions.double().cpu()
    T = s.shape[0]
    if s.shape != (T, T) or p.shape != (T, 2):
        raise ValueError(f"similarity must be (T, T) and positions (T, 2); got {tuple(s.shape)}, {tuple(p.shape)}")
    mask = admissible_pairs(T, p if radius_m is not None else None, recent_window, radius_m)
    best, idx = torch.where(mask, s, torch.full_like(s, -1.0)).max(dim=0)
    has = mask.any(dim=0)
    scores = torch.where(has, best.clamp_min(0.0), torch.zeros_like(best))
    matches = torch.where(has, idx, torch.full_like(idx, -1))
    return scores.numpy(), matches.numpy()


class PlaceGrid:
    """Spatial hash of stored steps: square cells of ``cell_m`` metres, each keeping its step indices (and each
    step's storage slot) in the order they were added (ascending). ``near`` returns, ascending, every step below
    ``m`` stored in a cell the disc of ``radius_m`` around a position touches: a superset of the steps within the
    radius (the caller's exact distance test then gives what a scan of every stored step gives). ``cap``: each
    cell keeps, of its steps below the ``floor`` of the latest ``add``, only the newest ``cap`` (the older ones are
    evicted as the floor passes them and returned by ``add``), and ``near`` returns of the steps below ``m`` only
    the newest ``cap`` of each cell; None: every step is kept and returned."""

    def __init__(self, cell_m: float, cap: int | None = None) -> None:
        if not cell_m > 0:
            raise ValueError(f"PlaceGrid: cell_m={cell_m} must be > 0 metres")
        if cap is not None and (int(cap) != cap or cap < 1):
            raise ValueError(f"PlaceGrid: cap={cap!r} must be an integer >= 1 or None")
        self.cell = float(cell_m)
        self.cap = None if cap is None else int(cap)
        # (i, j) -> [steps int64 buffer, slots int64 buffer, start, end, count below the floor]
        self._cells: dict[tuple[int, int], list] = {}
        self._above: deque[tuple[int, tuple[int, int]]] = deque()  # (step, cell) of the steps not yet below floor
        self._size = 0

    def __len__(self) -> int:
        """Steps stored (over every cell)."""
        return self._size

    @property
    def cells(self) -> int:
        """Cells holding at least one step."""
        return sum(1 for e in self._cells.values() if e[3] > e[2])

    def _key(self, xy: np.ndarray) -> tuple[int, int]:
        return math.floor(xy[0] / self.cell), math.floor(xy[1] / self.cell)

    def add(self, step: int, xy: np.ndarray, floor: int = 0, slot: int | None = None) -> list[tuple[int, int]]:
        """Store ``step`` (larger than every step stored before) at position ``xy`` (2,) metres, in storage slot
        ``slot`` (None: the step itself); ``floor``: no later ``near`` asks for ``m`` below it (not decreasing).
        Returns the (step, slot) pairs evicted by the cap (none without one)."""
        key = self._key(xy)
        entry = self._cells.get(key)
        if entry is None:
            entry = self._cells[key] = [np.empty(8, np.int64), np.empty(8, np.int64), 0, 0, 0]
        steps, slots, a, b, _ = entry
        if b == len(steps):  # full: shift down what was evicted, or double
            if a > 0:
                steps[: b - a], slots[: b - a] = steps[a:b].copy(), slots[a:b].copy()
                entry[2], entry[3] = a, b = 0, b - a
            if b == len(steps):
                entry[0] = steps = np.concatenate([steps, np.empty_like(steps)])
                entry[1] = slots = np.concatenate([slots, np.empty_like(slots)])
        steps[b], slots[b] = step, step if slot is None else slot
        entry[3] = b + 1
        self._size += 1
        if self.cap is None:
            return []
        self._above.append((step, key))
        evicted = []
        while self._above and self._above[0][0] < floor:  # the floor passed it: one more below it in its cell
            _, k = self._above.popleft()
            e = self._cells[k]
            e[4] += 1
            if e[4] > self.cap:  # the oldest of the cell (its steps below the floor come first)
                evicted.append((int(e[0][e[2]]), int(e[1][e[2]])))
                e[2] += 1
                e[4] -= 1
                self._size -= 1
        return evicted

    def _near(self, xy: np.ndarray, radius_m: float, m: int) -> tuple[np.ndarray, np.ndarray]:
        """(steps, slots), both (K,) int64, steps ascending: see ``near``."""
        c = self.cell
        x, y = float(xy[0]), float(xy[1])
        reach = radius_m * (1 + 1e-9) + 1e-12  # rounding slack: never miss a step the exact test would keep
        i0, i1 = math.floor((x - reach) / c), math.floor((x + reach) / c)
        j0, j1 = math.floor((y - reach) / c), math.floor((y + reach) / c)
        reach2 = reach * reach
        parts, sparts = [], []
        for i in range(i0, i1 + 1):
            dx = max(i * c - x, 0.0, x - (i + 1) * c)  # distance to the cell's square along x
            for j in range(j0, j1 + 1):
                entry = self._cells.get((i, j))
                if entry is None:
                    continue
                dy = max(j * c - y, 0.0, y - (j + 1) * c)
                if dx * dx + dy * dy > reach2:
                    continue
                steps, slots, a, b, _ = entry
                k = b if b == a or steps[b - 1] < m else a + int(np.searchsorted(steps[a:b], m))
                lo = a if self.cap is None else max(a, k - self.cap)
                if k > lo:
                    parts.append(steps[lo:k])
                    sparts.append(slots[lo:k])
        if not parts:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        if len(parts) == 1:
            return parts[0].copy(), sparts[0].copy()
        st, sl = np.concatenate(parts), np.concatenate(sparts)
        order = np.argsort(st, kind="stable")
        return st[order], sl[order]

    def near(self, xy: np.ndarray, radius_m: float, m: int) -> np.ndarray:
        """(K,) int64 ascending: the stored steps < ``m`` in the cells whose square comes within ``radius_m``
        (plus rounding slack) of ``xy`` (2,) metres (with a cap, the newest ``cap`` of each cell)."""
        return self._near(xy, radius_m, m)[0]


class LoopClosureDetector:
    """Online loop-closure detection over one episode.

    similarity: ``(query (D,), memory (M, D)) -> (M,)`` in [0, 1] (a describer's ``similarity``).
    radius_m: closeness gate on the measured positions (None: no spatial gate); recent_window: steps excluded
    before the current one; alpha: score threshold for reporting a match; sequence: compare sequences of views
    (``sequence_matching.SequenceSpec``; None or length 1: the single view, the paper). Descriptors are kept in a
    growing buffer (amortised doubling); with a closeness gate, the stored steps are also indexed by a spatial
    hash (``PlaceGrid``, cells of ``radius_m / 2``), so a query looks only at the steps stored in the cells the
    gate's disc touches, not at every stored position: a step costs O(steps near the position + admissible steps
    x sequence length), and the admissible set, scores and matches are those of the scan over every stored step.
    place_cap: search, of each such cell, only its newest ``place_cap`` steps older than the recency window (a
    bounded search where a route returns to the same places again and again; None, the default: every step); the
    older ones are evicted from the store as the recency window passes them (their slots are reused: with
    single views the store holds at most occupied cells x place_cap + recent_window steps; with a sequence the
    descriptors are kept, the offsets may need them) and listed by ``pop_evicted``.
    """

    def __init__(self, similarity: Similarity, radius_m: float | None = AUTHORS_RADIUS_M,
                 recent_window: int = AUTHORS_RECENT_WINDOW, alpha: float = 0.9,
                 sequence: SequenceSpec | None = None, place_cap: int | None = None) -> None:
        if place_cap is not None and radius_m is None:
            raise ValueError("place_cap needs the closeness gate (radius_m): it caps the steps searched per place")
        if recent_window < 1:
            raise ValueError(f"recent_window must be >= 1 (a step never matches itself), got {recent_window}")
        if radius_m is not None and radius_m <= 0:
            raise ValueError(f"radius_m must be > 0 or None, got {radius_m}")
        self.similarity = similarity
        self.radius_m = radius_m
        self.recent_window = int(recent_window)
        self.alpha = float(alpha)
        self.sequence = sequence if sequence is not None and sequence.enabled else None
        self.place_cap = place_cap
        PlaceGrid(1.0, place_cap)  # checks place_cap before any work
        self.reset()

    def reset(self) -> None:
        """Forget every stored step (start of a new episode)."""
        self._desc: torch.Tensor | None = None
        self._pos_np = np.zeros((0, 2), dtype=np.float64)  # positions; ``_pos`` is a torch view of the same memory
        self._pos = torch.from_numpy(self._pos_np)
        self._prog = np.zeros(0, dtype=np.float64)  # cumulative progress (metres) with a sequence
        self._n = 0        # steps added
        self._slots = 0    # storage rows used (= steps without eviction)
        self._free: list[int] = []      # rows of evicted steps, reused
        self._evicted: list[int] = []   # steps evicted since the last ``pop_evicted``
        self._evict = self.place_cap is not None and self.sequence is None
        self._grid = PlaceGrid(self.radius_m / 2, self.place_cap) if self.radius_m is not None else None
        # per step of ``step``: the best admissible score and that step (``scores`` / ``recalled``)
        self._scores, self._recalled, self._steps = np.zeros(64), np.zeros(64, np.int64), 0

    def __len__(self) -> int:
        """Steps added (the index of the next step)."""
        return self._n

    @property
    def stored(self) -> int:
        """Steps whose descriptor is still held (``len(self)`` without ``place_cap``)."""
        return self._slots - len(self._free)

    def pop_evicted(self) -> list[int]:
        """The steps ``place_cap`` evicted since the last call (ascending per cell), never recalled again."""
        out, self._evicted = self._evicted, []
        return out

    @property
    def scores(self) -> np.ndarray:
        """(steps,) float64: per call of ``step``, the best admissible score (0 when none)."""
        return self._scores[: self._steps]

    @property
    def recalled(self) -> np.ndarray:
        """(steps,) int64: per call of ``step``, the best admissible step (-1 when none)."""
        return self._recalled[: self._steps]

    @property
    def descriptors(self) -> torch.Tensor:
        """(M, D) stored descriptors, step order (with ``place_cap``: storage rows, evicted ones reused)."""
        return self._desc[: self._slots] if self._desc is not None else torch.zeros(0, 0)

    @property
    def positions(self) -> torch.Tensor:
        """(M, 2) stored positions (metres), step order (with ``place_cap``: storage rows)."""
        return self._pos[: self._slots]

    @staticmethod
    def _xy(position: np.ndarray | torch.Tensor) -> np.ndarray:
        if isinstance(position, torch.Tensor):
            position = position.detach().cpu().numpy()
        return np.asarray(position, dtype=np.float64).reshape(-1)[:2]

    def _next_progress(self, motion: np.ndarray | torch.Tensor | None) -> float:
        """Cumulative progress of the next step from its measured egomotion (3,) (needed with a sequence)."""
        if self.sequence is None:
            return 0.0
        if motion is None:
            raise ValueError("a sequence LoopClosureDetector needs each step's measured egomotion (motion=(dx, dy, "
                             "dtheta))")
        if isinstance(motion, torch.Tensor):
            motion = motion.detach().cpu().numpy()
        inc = float(progress_increment(np.asarray(motion, dtype=np.float64).reshape(-1)[:3], self.sequence.turn_m))
        return (float(self._prog[self._n - 1]) if self._n else 0.0) + inc

    def _grow(self, d: torch.Tensor) -> None:
        """Allocate (64 steps) or double every buffer together; progress keeps one slot more, for the next step
        a sequence query looks at before it is stored."""
        n, cap = self._slots, 64 if self._desc is None else 2 * self._desc.shape[0]
        desc = torch.empty(cap, d.numel(), dtype=d.dtype, device=d.device)
        pos, prog = np.empty((cap, 2), dtype=np.float64), np.empty(cap + 1, dtype=np.float64)
        if n:
            desc[:n], pos[:n], prog[:n] = self._desc[:n], self._pos_np[:n], self._prog[:n]
        self._desc, self._pos_np, self._prog = desc, pos, prog
        self._pos = torch.from_numpy(self._pos_np)

    def add(self, descriptor: torch.Tensor, position: np.ndarray | torch.Tensor,
            motion: np.ndarray | torch.Tensor | None = None) -> None:
        """Store the descriptor (D,), position (2,) (and, with a sequence, the progress of the measured egomotion
        ``motion`` (3,)) of the next step; buffers grow by doubling."""
        self._add(descriptor, position, self._next_progress(motion))

    def _add(self, descriptor: torch.Tensor, position: np.ndarray | torch.Tensor, prog: float) -> None:
        d = descriptor.detach().reshape(-1)
        if self._desc is not None and d.numel() != self._desc.shape[1]:
            raise ValueError(f"descriptor has {d.numel()} values, the store holds {self._desc.shape[1]}")
        if self._free:  # a row an evicted step left (only with eviction)
            slot = self._free.pop()
        else:
            if self._desc is None or self._slots == self._desc.shape[0]:
                self._grow(d)
            slot, self._slots = self._slots, self._slots + 1
        self._desc[slot] = d
        xy = self._pos_np[slot] = self._xy(position)
        self._prog[slot] = prog  # slot = step with a sequence (no eviction)
        if self._grid is not None:  # the queries after this step search steps < at least n + 2 - recent_window
            for step, row in self._grid.add(self._n, xy, self._n + 2 - self.recent_window, slot):
                self._evicted.append(step)
                if self._evict:
                    self._free.append(row)
        self._n += 1

    def query(self, descriptor: torch.Tensor, position: np.ndarray | torch.Tensor,
              motion: np.ndarray | torch.Tensor | None = None) -> tuple[float, int]:
        """Best admissible earlier step for the *next* step (index ``len(self)``): (score, match or -1).

        The masks of ``admissible_mask``, evaluated on the stored prefix the recency gate leaves (steps
        ``0 .. t - recent_window``) in numpy; the similarity is computed for the admissible steps only (with a
        sequence, ``motion`` is the next step's measured egomotion (3,))."""
        return self._query(descriptor, position, self._next_progress(motion))

    def _query(self, descriptor: torch.Tensor, position: np.ndarray | torch.Tensor, prog: float) -> tuple[float, int]:
        t = self._n
        m = min(t, t - self.recent_window + 1)
        if m <= 0:
            return 0.0, -1
        idx = None  # None: every stored step of the prefix
        if self.radius_m is not None:  # the steps < m within radius_m, ascending (as a scan of the prefix)
            xy = self._xy(position)
            near, rows = self._grid._near(xy, self.radius_m, m)
            d2 = ((self._pos_np[rows] - xy) ** 2).sum(-1)
            keep = d2 < self.radius_m ** 2
            idx, rows = near[keep], rows[keep]
            if idx.size == 0:
                return 0.0, -1
        if self.sequence is None:  # only the admissible rows
            stored = self._desc[:m] if idx is None else self._desc.index_select(
                0, torch.from_numpy(rows).to(self._desc.device))
            sims = self.similarity(descriptor.detach().reshape(-1), stored)
        else:
            sims = self._sequence_similarity(descriptor, np.arange(m) if idx is None else idx, prog)
        best = int(torch.argmax(sims))
        return max(float(sims[best]), 0.0), best if idx is None else int(idx[best])

    def _sequence_similarity(self, descriptor: torch.Tensor, memory: np.ndarray, prog: float) -> torch.Tensor:
        """(M,) mean similarity over the sequence offsets between the next step and the memory steps (M,)."""
        t = self._n
        self._prog[t] = prog  # the spare slot of the next step (``_add`` writes the same value): no copy per query
        p = self._prog[: t + 1]
        q = offset_frames(p, np.array([t]), self.sequence)[:, 0]
        a = offset_frames(p, memory, self.sequence)
        cur = descriptor.detach().reshape(-1)
        total = None
        for j in range(self.sequence.length):
            dq = cur if q[j] == t else self._desc[int(q[j])]
            s = self.similarity(dq, self._desc.index_select(0, torch.from_numpy(a[j]).to(self._desc.device)))
            s = s.detach().double().cpu()  # summed in float64, in offset order, as ``sequence_similarity``
            total = s if total is None else total + s
        return total / self.sequence.length

    def step(self, descriptor: torch.Tensor, position: np.ndarray | torch.Tensor,
             motion: np.ndarray | torch.Tensor | None = None) -> LoopClosureMatch | None:
        """Query, then store the current step (its best score and recalled step go to ``scores`` /
        ``recalled``, whatever alpha). Returns the match when ``score >= alpha``, else None."""
        prog = self._next_progress(motion)
        score, match = self._query(descriptor, position, prog)
        t = self._n
        self._add(descriptor, position, prog)
        if self._steps == len(self._scores):
            self._scores = np.concatenate([self._scores, np.zeros_like(self._scores)])
            self._recalled = np.concatenate([self._recalled, np.zeros_like(self._recalled)])
        self._scores[self._steps], self._recalled[self._steps] = score, match
        self._steps += 1
        if match >= 0 and score >= self.alpha:
            return LoopClosureMatch(step=t, match=match, score=score)
        return None


def match_labels(pose: np.ndarray, recalled: np.ndarray, radius_m: float = LABEL_RADIUS_M) -> np.ndarray:
    """(T,) bool: the step ``recalled[b]`` (-1: none) lies within ``radius_m`` metres of step b on the true poses
    pose (T, >=2) (the "match" labels of ``evaluation.fig6.frame_labels``)."""
    a = np.asarray(recalled, dtype=np.int64)
    p = np.asarray(pose, dtype=np.float64)
    d = np.linalg.norm(p[np.maximum(a, 0), :2] - p[:, :2], axis=1)
    return (a >= 0) & (d < radius_m)
