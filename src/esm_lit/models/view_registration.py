"""Loop-closure pose correction: register the per-frame map of the recalled view with the current one.

An option of the GU's correction step (``corrector: register``), beside the paper's learned 3D-CNN corrector. When
the Place Unit recognises step ``a`` at step ``t``, the two views were taken from nearly the same place and heading
(the PU is trained on same-view positives), so their per-frame free-space maps (the mapper's output for one frame,
``BVU.single_from_observation``: a view wedge) overlap heavily, like two laser scans. The HDU's relative pose
``rel`` of t in the frame of a (dead-reckoned, carrying the drift accumulated since a) is refined by a grid search
over perturbations ``rel ∘ eps`` (turns up to ``max_turn_deg``, shifts up to ``max_shift_m`` along both axes): the
recalled map, warped into each candidate frame of t (``geometry.warp_map``, the one convention), is scored against
the current map by the cosine of the two free-space beliefs over the cells both windows cover. The best candidate
is accepted when its score is at least ``min_score`` and beats ``rel`` by ``min_gain``.

No parameters are learned; one registration is a batched ``grid_sample`` of K = (2T + 1)(2S + 1)^2 maps
(31 x 17 x 17 = 8,959 maps of 32 x 32 cells at the defaults; its cost: docs/notes/2026-12-cost-measurements.md),
evaluated ``chunk`` candidates at a time (the scores do not depend on the chunk; it bounds the temporaries).

``search``:
* ``grid`` (default): every candidate of the grid (the exact search);
* ``coarse_to_fine``: the grid subsampled every ``coarse_turn`` turn and ``coarse_shift`` shift steps (each axis's
  ends kept), scored on maps smoothed by a box filter of ``coarse_shift`` cells (a wider peak the sparse grid
  cannot step over), then the full-resolution grid around the ``top_k`` best coarse candidates (within one
  coarse step in each axis), scored as ``grid`` scores them. The identity is always among the fine candidates, so
  ``score_before`` is the grid's; the best may differ from the grid's where the score has a far-off peak the coarse
  stage misses (tests/models/test_view_registration.py compares the two).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

import torch.nn.functional as F

from esm_lit import geometry as G

#: the search modes (module docstring)
SEARCHES: tuple[str, ...] = ("grid", "coarse_to_fine")


@dataclass(frozen=True)
class Registration:
    """``rel`` the refined pose (3,) of t in the frame of a (the HDU's when not accepted), ``score`` the best
    cosine, ``score_before`` the cosine at the HDU's relative pose, ``accepted``."""

    rel: np.ndarray
    score: float
    score_before: float
    accepted: bool


class ViewRegistration:
    """Refine the relative pose of two egocentric per-frame maps of side ``extent`` metres (module docstring).

    max_turn_deg / turn_step_deg: rotation search (degrees); max_shift_m / shift_step_m: translation search
    (metres, both axes); min_score, min_gain: acceptance thresholds on the cosine in [0, 1]; fraction: the share
    of an accepted correction that is applied (``correction``), < 1 damps the effect of a wrong registration.
    search: ``grid`` | ``coarse_to_fine``; coarse_turn / coarse_shift: grid steps per coarse step (integers >= 1);
    top_k: coarse candidates refined; chunk: candidates warped at a time (module docstring).
    """

    def __init__(self, extent: float, max_turn_deg: float = 30.0, turn_step_deg: float = 2.0,
                 max_shift_m: float = 1.92, shift_step_m: float = 0.24, min_score: float = 0.5,
                 min_gain: float = 0.0, fraction: float = 0.25, search: str = "grid", coarse_turn: int = 3,
                 coarse_shift: int = 2, top_k: int = 4, chunk: int = 1024):
        if search not in SEARCHES:
            raise ValueError(f"search={search!r}: choose one of {list(SEARCHES)}")
        for name, v in (("coarse_turn", coarse_turn), ("coarse_shift", coarse_shift), ("top_k", top_k),
                        ("chunk", chunk)):
            if int(v) != v or v < 1:
                raise ValueError(f"{name}={v!r} must be an integer >= 1")
        for name, v in (("extent", extent), ("turn_step_deg", turn_step_deg), ("shift_step_m", shift_step_m)):
            if not v > 0:
                raise ValueError(f"{name}={v} must be > 0")
        for name, v in (("max_turn_deg", max_turn_deg), ("max_shift_m", max_shift_m), ("min_gain", min_gain)):
            if v < 0:
                raise ValueError(f"{name}={v} must be >= 0")
        if not 0.0 <= min_score <= 1.0:
            raise ValueError(f"min_score={min_score} must lie in [0, 1]")
        if not 0.0 < fraction <= 1.0:
            raise ValueError(f"fraction={fraction} must lie in (0, 1]")
        self.fraction = float(fraction)
        self.extent, self.min_score, self.min_gain = float(extent), float(min_score), float(min_gain)
        self.search, self.top_k, self.chunk = search, int(top_k), int(chunk)
        self.coarse_turn, self.coarse_shift = int(coarse_turn), int(coarse_shift)
        nt, ns = int(round(max_turn_deg / turn_step_deg)), int(round(max_shift_m / shift_step_m))
        th, x, y = np.meshgrid(np.radians(np.arange(-nt, nt + 1) * turn_step_deg),
                               np.arange(-ns, ns + 1) * shift_step_m, np.arange(-ns, ns + 1) * shift_step_m,
                               indexing="ij")
        eps = np.stack([x.ravel(), y.ravel(), th.ravel()], 1)
        it, ix, iy = (a.ravel() for a in np.meshgrid(np.arange(-nt, nt + 1), np.arange(-ns, ns + 1),
                                                      np.arange(-ns, ns + 1), indexing="ij"))
        idx = np.stack([ix, iy, it], 1)                                             # (K,3) the same, in grid steps
        # the identity first (ties keep the HDU's pose), then by size of the perturbation
        size = np.abs(eps[:, 2]) / math.radians(turn_step_deg) + np.hypot(eps[:, 0], eps[:, 1]) / shift_step_m
        order = np.argsort(size, kind="stable")
        self.eps, self.idx = eps[order], idx[order]
        coarse = np.ones(len(order), bool)
        for axis, (n, f) in enumerate(((ns, self.coarse_shift), (ns, self.coarse_shift), (nt, self.coarse_turn))):
            coarse &= (self.idx[:, axis] % f == 0) | (np.abs(self.idx[:, axis]) == n)
        self._coarse = np.flatnonzero(coarse)                                        # rows of eps, identity first
        self._row = {tuple(r): k for k, r in enumerate(self.idx.tolist())}

    def _scores(self, ref: torch.Tensor, cur: torch.Tensor, cands: np.ndarray) -> torch.Tensor:
        """(K,) cosine of ``cur`` (N,N) with ``ref`` (1,N,N) warped into each candidate pose (K,3), over the cells
        the warped window covers; ``chunk`` candidates at a time."""
        both = torch.cat([ref, torch.ones_like(ref)])[None]                        # (1,2,N,N)
        out = []
        for i in range(0, len(cands), self.chunk):
            c = cands[i:i + self.chunk]
            warped, covered = G.warp_map(both.expand(len(c), -1, -1, -1), c, self.extent).unbind(1)
            w = warped.flatten(1)
            v = (cur[None] * covered).flatten(1)
            out.append((w * v).sum(1) / (w.norm(dim=1) * v.norm(dim=1)).clamp_min(1e-9))
        return torch.cat(out)

    def _refine(self, coarse_rows: np.ndarray) -> np.ndarray:
        """Rows of ``eps`` (ascending, the identity among them) within one coarse step of the given rows."""
        rows = {0}
        ft, fs = self.coarse_turn, self.coarse_shift
        for r in coarse_rows:
            x, y, t = self.idx[r]
            for dt in range(-ft + 1, ft):
                for dx in range(-fs + 1, fs):
                    for dy in range(-fs + 1, fs):
                        k = self._row.get((x + dx, y + dy, t + dt))
                        if k is not None:
                            rows.add(k)
        return np.array(sorted(rows), np.int64)

    @torch.no_grad()
    def __call__(self, ref: torch.Tensor, cur: torch.Tensor, rel) -> Registration:
        """ref (N,N) the per-frame map of the recalled step a, cur (N,N) the one of step t, rel (3,) the HDU's pose
        of t in the frame of a (metres, radians)."""
        rel = np.asarray(rel, np.float64).reshape(3)
        ref = ref.detach().float().reshape(1, *ref.shape[-2:])
        cur = cur.detach().float().reshape(*ref.shape[-2:])
        if float(ref.norm()) <= 1e-9 or float(cur.norm()) <= 1e-9:
            return Registration(rel, 0.0, 0.0, False)  # an empty view: nothing to register
        rows = np.arange(len(self.eps))
        if self.search == "coarse_to_fine":
            f = self.coarse_shift
            if f > 1:  # smoothed maps for the sparse grid (box filter of f cells, the same size out)
                box = lambda m: F.avg_pool2d(F.pad(m[None], ((f - 1) // 2, f // 2) * 2), f, 1)[0]  # noqa: E731
                sref, scur = box(ref), box(cur[None])[0]
            else:
                sref, scur = ref, cur
            coarse = self._coarse
            s = self._scores(sref, scur, G.compose(rel[None], self.eps[coarse]))
            top = coarse[torch.topk(s, min(self.top_k, len(s))).indices.numpy()]
            rows = self._refine(top)
        cands = G.compose(rel[None], self.eps[rows])                               # (K,3) poses of t in a
        scores = self._scores(ref, cur, cands)
        k = int(torch.argmax(scores))
        best, before = float(scores[k]), float(scores[0])                          # rows[0] is the identity
        ok = best >= self.min_score and best - before >= self.min_gain
        return Registration(cands[k] if ok else rel, best, before, ok)

    def correction(self, pose_t, pose_a, res: Registration) -> np.ndarray:
        """The pose change (3,) to apply in the frame of t so that t sits at ``pose_a ∘ res.rel``, scaled by
        ``fraction`` (componentwise, a small-motion approximation of the SE(2) interpolation)."""
        c = G.relative(np.asarray(pose_t, np.float64), G.compose(np.asarray(pose_a, np.float64), res.rel))
        return c * self.fraction


__all__ = ["ViewRegistration", "Registration", "SEARCHES"]
