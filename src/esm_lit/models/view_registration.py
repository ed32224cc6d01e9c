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
(31 x 17 x 17 = 8,959 maps of 32 x 32 cells at the defaults; its cost: docs/notes/2026-12-cost-measurements.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from esm_lit import geometry as G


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
    """

    def __init__(self, extent: float, max_turn_deg: float = 30.0, turn_step_deg: float = 2.0,
                 max_shift_m: float = 1.92, shift_step_m: float = 0.24, min_score: float = 0.5,
                 min_gain: float = 0.0, fraction: float = 0.25):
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
        nt, ns = int(round(max_turn_deg / turn_step_deg)), int(round(max_shift_m / shift_step_m))
        th, x, y = np.meshgrid(np.radians(np.arange(-nt, nt + 1) * turn_step_deg),
                               np.arange(-ns, ns + 1) * shift_step_m, np.arange(-ns, ns + 1) * shift_step_m,
                               indexing="ij")
        eps = np.stack([x.ravel(), y.ravel(), th.ravel()], 1)
        # the identity first (ties keep the HDU's pose), then by size of the perturbation
        size = np.abs(eps[:, 2]) / math.radians(turn_step_deg) + np.hypot(eps[:, 0], eps[:, 1]) / shift_step_m
        self.eps = eps[np.argsort(size, kind="stable")]

    @torch.no_grad()
    def __call__(self, ref: torch.Tensor, cur: torch.Tensor, rel) -> Registration:
        """ref (N,N) the per-frame map of the recalled step a, cur (N,N) the one of step t, rel (3,) the HDU's pose
        of t in the frame of a (metres, radians)."""
        rel = np.asarray(rel, np.float64).reshape(3)
        ref = ref.detach().float().reshape(1, *ref.shape[-2:])
        cur = cur.detach().float().reshape(*ref.shape[-2:])
        if float(ref.norm()) <= 1e-9 or float(cur.norm()) <= 1e-9:
            return Registration(rel, 0.0, 0.0, False)  # an empty view: nothing to register
        cands = G.compose(rel[None], self.eps)                                    # (K,3) poses of t in a
        both = torch.cat([ref, torch.ones_like(ref)])[None].expand(len(cands), -1, -1, -1).contiguous()
        warped, covered = G.warp_map(both, cands, self.extent).unbind(1)          # (K,N,N): ref in t; its window
        w = warped.flatten(1)
        c = (cur[None] * covered).flatten(1)
        scores = (w * c).sum(1) / (w.norm(dim=1) * c.norm(dim=1)).clamp_min(1e-9)
        k = int(torch.argmax(scores))
        best, before = float(scores[k]), float(scores[0])
        ok = best >= self.min_score and best - before >= self.min_gain
        return Registration(cands[k] if ok else rel, best, before, ok)

    def correction(self, pose_t, pose_a, res: Registration) -> np.ndarray:
        """The pose change (3,) to apply in the frame of t so that t sits at ``pose_a ∘ res.rel``, scaled by
        ``fraction`` (componentwise, a small-motion approximation of the SE(2) interpolation)."""
        c = G.relative(np.asarray(pose_t, np.float64), G.compose(np.asarray(pose_a, np.float64), res.rel))
        return c * self.fraction


__all__ = ["ViewRegistration", "Registration"]
