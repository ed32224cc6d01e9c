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


class LoopClosureDetector:
    """Online loop-closure detection over one episode.

    similarity: ``(query (D,), memory (M, D)) -> (M,)`` in [0, 1] (a describer's ``similarity``).
    radius_m: closeness gate on the measured positions (None: no spatial gate); recent_window: steps excluded
    before the current one; alpha: score threshold for reporting a match; sequence: compare sequences of views
    (``sequence_matching.SequenceSpec``; None or length 1: the single view, the paper). Descriptors are kept in a
    growing buffer (amortised doubling), so a step costs O(admissible steps x sequence length).
    """

    def __init__(self, similarity: Similarity, radius_m: float | None = AUTHORS_RADIUS_M,
                 recent_window: int = AUTHORS_RECENT_WINDOW, alpha: float = 0.9,
                 sequence: SequenceSpec | None = None) -> None:
        if recent_window < 1:
            raise ValueError(f"recent_window must be >= 1 (a step never matches itself), got {recent_window}")
        if radius_m is not None and radius_m <= 0:
            raise ValueError(f"radius_m must be > 0 or None, got {radius_m}")
        self.similarity = similarity
        self.radius_m = radius_m
        self.recent_window = int(recent_window)
        self.alpha = float(alpha)
        self.sequence = sequence if sequence is not None and sequence.enabled else None
        self.reset()

    def reset(self) -> None:
        """Forget every stored step (start of a new episode)."""
        self._desc: torch.Tensor | None = None
        self._pos_np = np.zeros((0, 2), dtype=np.float64)  # positions; ``_pos`` is a torch view of the same memory
        self._pos = torch.from_numpy(self._pos_np)
        self._prog = np.zeros(0, dtype=np.float64)  # cumulative progress (metres) with a sequence
        self._n = 0
        #: per step of ``step``: the best admissible score (0 when none) and that step (-1 when none)
        self.scores: list[float] = []
        self.recalled: list[int] = []

    def __len__(self) -> int:
        return self._n

    @property
    def descriptors(self) -> torch.Tensor:
        """(M, D) stored descriptors, step order."""
        return self._desc[: self._n] if self._desc is not None else torch.zeros(0, 0)

    @property
    def positions(self) -> torch.Tensor:
        """(M, 2) stored positions (metres), step order."""
        return self._pos[: self._n]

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
        n, cap = self._n, 64 if self._desc is None else 2 * self._desc.shape[0]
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
        if self._desc is None or self._n == self._desc.shape[0]:
            self._grow(d)
        self._desc[self._n] = d
        self._pos_np[self._n] = self._xy(position)
        self._prog[self._n] = prog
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
        if self.radius_m is not None:
            d2 = ((self._pos_np[:m] - self._xy(position)) ** 2).sum(-1)
            idx = np.flatnonzero(d2 < self.radius_m ** 2)
            if idx.size == 0:
                return 0.0, -1
        if self.sequence is None:  # only the admissible rows
            stored = self._desc[:m] if idx is None else self._desc.index_select(
                0, torch.from_numpy(idx).to(self._desc.device))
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
        self.scores.append(score)
        self.recalled.append(match)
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
