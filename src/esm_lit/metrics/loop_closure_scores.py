"""Per-frame loop-closure scores from a frame-by-frame distance or similarity matrix, gated as the authors did.

authors_code.md §5.3: ``S = mat2gray(D)`` (global min-max over the whole N x N matrix); similarity = 1 - S for
distances (ESMN's L1 embedding distances, pixel-wise distances) or S for similarities (BoW). A memory frame a is
admissible for query frame b when a < b and (b - a)**2 >= recent_window**2 (at least ``recent_window`` frames older,
80 in the paper) and, with poses given, the squared ground-truth distance is < radius**2 (sqrt(10) = 3.162 m; the
authors gated ESMN and BoW, not pixel-wise). score(b) = max similarity over admissible a; 0 when none is.
"""
from __future__ import annotations


import torch
from torch import Tensor

from esm_lit.metrics._checks import _as_real, check_finite
from esm_lit.metrics._normalize import mat2gray
from esm_lit.settings.loop_closure import AUTHORS_RADIUS_M, AUTHORS_RECENT_WINDOW

KINDS = ("distance", "similarity")


def _check_poses(poses: Tensor | None, n: int) -> Tensor | None:
    if poses is None:
        return None
    poses = _as_real(poses, "poses")
    if poses.ndim != 2 or poses.shape[0] != n or poses.shape[1] < 2:
        raise ValueError(f"poses must have shape (N, >=2) = ({n}, 3) (x, y, yaw), got {tuple(poses.shape)}")
    check_finite(poses, "poses")
    return poses.to(torch.float64)


def admissible_pairs(
    n: int, poses: Tensor | None = None, recent_window: int = AUTHORS_RECENT_WINDOW,
    radius: float | None = AUTHORS_RADIUS_M
) -> Tensor:
    """(N, N) bool, [a, b] True when memory frame a may close a loop with query frame b.

    a < b and (b - a)**2 >= recent_window**2; if ``poses`` (N, >=2; columns x, y in metres) and ``radius`` are
    given, also (x_a - x_b)**2 + (y_a - y_b)**2 < radius**2.
    """
    if recent_window < 0:
        raise ValueError(f"recent_window must be >= 0 frames, got {recent_window}")
    if radius is not None and not radius > 0:
        raise ValueError(f"radius must be > 0 metres or None, got {radius}")
    poses = _check_poses(poses, n)
    idx = torch.arange(n)
    a, b = idx[:, None], idx[None, :]
    ok = (a < b) & ((b - a) ** 2 >= recent_window**2)
    if poses is not None and radius is not None:
        xy = poses[:, :2]
        ok = ok & (((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1) < radius**2).to(ok.device)
    return ok


def authors_similarity(matrix: Tensor, kind: str = "distance") -> Tensor:
    """(N, N) float64 in [0, 1]: ``1 - mat2gray(matrix)`` for distances, ``mat2gray(matrix)`` for similarities
    (one min-max over the whole matrix, as the authors). matrix: (N, N) real, finite."""
    matrix = _as_real(matrix, "matrix")
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1] or matrix.numel() == 0:
        raise ValueError(f"matrix must be a non-empty square (N, N) tensor, got shape {tuple(matrix.shape)}")
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    check_finite(matrix, "matrix")
    s = mat2gray(matrix, name="matrix")
    return 1.0 - s if kind == "distance" else s


def loop_closure_scores(
    matrix: Tensor,
    poses: Tensor | None = None,
    kind: str = "distance",
    recent_window: int = AUTHORS_RECENT_WINDOW,
    radius: float | None = AUTHORS_RADIUS_M,
) -> Tensor:
    """Per-query-frame loop-closure scores, the authors' candidate gating.

    Args:
        matrix: (N, N) real, finite; [a, b] compares memory frame a with query frame b.
        poses: optional (N, >=2) ground-truth poses (x, y[, yaw]) in metres; enables the spatial gate.
        kind: "distance" (similarity = 1 - mat2gray(matrix)) or "similarity" (mat2gray(matrix)).
        recent_window: frames excluded as "recently visited" (>= 0).
        radius: spatial gate in metres (used only with poses); None disables it.

    Returns:
        (N,) float64 in [0, 1]: max admissible similarity per query frame, 0 where no pair is admissible.

    >>> import torch
    >>> d = torch.tensor([[0.0, 1.0, 4.0], [1.0, 0.0, 2.0], [4.0, 2.0, 0.0]])
    >>> loop_closure_scores(d, recent_window=1)
    tensor([0.0000, 0.7500, 0.5000], dtype=torch.float64)
    """
    sim = authors_similarity(matrix, kind)
    ok = admissible_pairs(matrix.shape[0], poses, recent_window, radius).to(sim.device)
    return torch.where(ok, sim, torch.zeros_like(sim)).amax(0)


def loop_closure_labels(poses: Tensor, recent_window: int = AUTHORS_RECENT_WINDOW,
                        radius: float = AUTHORS_RADIUS_M) -> Tensor:
    """Pose-derived labels: (N,) bool, frame b is a true revisit when some admissible frame a lies within radius.

    poses: (N, >=2) x, y in metres. The authors hand-set their labels instead (the final return stretch).
    """
    if poses is None:
        raise ValueError("loop_closure_labels needs poses")
    return admissible_pairs(poses.shape[0], poses, recent_window, radius).any(0)
