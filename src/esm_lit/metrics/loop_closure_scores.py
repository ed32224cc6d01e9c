"""Per-frame loop-closure scores from a frame-by-frame distance or similarity matrix, gated as the authors did.

authors_code.md §5.3: ``S = mat2gray(D)`` (global min-max over the whole N x N matrix); similarity = 1 - S for
distances (ESMN's L1 embedding distances, pixel-wise distances) or S for similarities (BoW). A memory frame a is
admissible for query frame b when a < b and (b - a)**2 >= recent_window**2 (at least ``recent_window`` frames older,
80 in the paper) and, with poses given, the squared ground-truth distance is < radius**2 (sqrt(10) = 3.162 m; the
authors gated ESMN and BoW, not pixel-wise). score(b) = max similarity over admissible a; 0 when none is.

Labels from the true poses (``LABELS``), the one definition every loop-closure number uses: frames a and b show the
same place when they lie within ``radius`` (1 m, ``LABEL_RADIUS_M``) of each other; ``"heading_free"`` asks no
more (the paper's convention: a place revisited facing the other way counts), ``"view_overlap"`` (place
recognition's convention) also asks their headings to differ by less than ``max_heading_deg``
(``LABEL_HEADING_DEG``, 45 degrees; the difference wrapped with ``geometry.wrap_angle``).
"""
from __future__ import annotations


import math

import numpy as np
import torch
from torch import Tensor

from esm_lit.geometry import wrap_angle
from esm_lit.metrics._checks import _as_real, check_finite
from esm_lit.metrics._normalize import mat2gray
from esm_lit.settings.loop_closure import (AUTHORS_RADIUS_M, AUTHORS_RECENT_WINDOW, LABEL_HEADING_DEG,
                                           LABEL_RADIUS_M)

KINDS = ("distance", "similarity")
#: the two label conventions (module docstring)
LABELS = ("heading_free", "view_overlap")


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


def check_labels(labels: str, radius: float = LABEL_RADIUS_M, max_heading_deg: float = LABEL_HEADING_DEG) -> None:
    """ValueError unless ``labels`` is one of ``LABELS``, radius > 0 m and 0 < max_heading_deg <= 180."""
    if labels not in LABELS:
        raise ValueError(f"labels={labels!r}: choose one of {list(LABELS)}")
    if not 0 < radius < math.inf:
        raise ValueError(f"label radius must be a finite number > 0 metres, got {radius}")
    if not 0 < max_heading_deg <= 180:
        raise ValueError(f"max_heading_deg must be in (0, 180] degrees, got {max_heading_deg}")


def same_place(pose_a: Tensor, pose_b: Tensor, labels: str = "heading_free", radius: float = LABEL_RADIUS_M,
               max_heading_deg: float = LABEL_HEADING_DEG) -> Tensor:
    """Bool, broadcast over the leading dims: poses a and b (..., >=2; x, y metres[, yaw radians]) show the same
    place under ``labels``: (x_a - x_b)**2 + (y_a - y_b)**2 < radius**2, and for ``"view_overlap"`` also
    |wrap(yaw_a - yaw_b)| < max_heading_deg (which needs the yaw column).

    >>> a = torch.tensor([0.0, 0.0, 0.0]); b = torch.tensor([[0.5, 0.0, 3.1416], [0.5, 0.0, 0.3]])
    >>> same_place(a, b).tolist(), same_place(a, b, "view_overlap").tolist()
    ([True, True], [False, True])
    """
    check_labels(labels, radius, max_heading_deg)
    pose_a, pose_b = torch.as_tensor(pose_a, dtype=torch.float64), torch.as_tensor(pose_b, dtype=torch.float64)
    need = 3 if labels == "view_overlap" else 2
    if pose_a.shape[-1] < need or pose_b.shape[-1] < need:
        raise ValueError(f"labels={labels!r} needs poses (..., {need}) (x, y{', yaw' * (need == 3)}), got "
                         f"{tuple(pose_a.shape)} and {tuple(pose_b.shape)}")
    ok = ((pose_a[..., :2] - pose_b[..., :2]) ** 2).sum(-1) < radius**2
    if labels == "view_overlap":
        turn = torch.from_numpy(np.abs(wrap_angle((pose_a[..., 2] - pose_b[..., 2]).cpu().numpy())))
        ok = ok & (turn < math.radians(max_heading_deg)).to(ok.device)
    return ok


def true_matches(poses: Tensor, labels: str = "heading_free", radius: float = LABEL_RADIUS_M,
                 max_heading_deg: float = LABEL_HEADING_DEG) -> Tensor:
    """(N, N) bool, [a, b] True when frames a and b show the same place (``same_place``) on the true poses
    (N, >=2; (N, 3) for ``"view_overlap"``). Symmetric; admissibility is not applied (``admissible_pairs``)."""
    poses = _as_real(poses, "poses")
    if poses.ndim != 2:
        raise ValueError(f"poses must have shape (N, 3) (x, y, yaw), got {tuple(poses.shape)}")
    check_finite(poses, "poses")
    return same_place(poses[:, None, :], poses[None, :, :], labels, radius, max_heading_deg)


def recall_labels(poses: Tensor, recalled: Tensor, labels: str = "heading_free", radius: float = LABEL_RADIUS_M,
                  max_heading_deg: float = LABEL_HEADING_DEG) -> Tensor:
    """(N,) bool "match" labels: the frame ``recalled[b]`` (int (N,), -1: none) shows the same place as query b
    (``same_place`` on the true poses (N, >=2)): a reported loop closure is correct only if it recalls that place."""
    poses = torch.as_tensor(poses, dtype=torch.float64)
    recalled = torch.as_tensor(recalled, dtype=torch.long)
    if poses.ndim != 2 or recalled.shape != (poses.shape[0],):
        raise ValueError(f"poses must be (N, 3) and recalled (N,), got {tuple(poses.shape)}, {tuple(recalled.shape)}")
    if bool((recalled >= poses.shape[0]).any()) or bool((recalled < -1).any()):
        raise ValueError(f"recalled must hold frame indices in [0, {poses.shape[0]}) or -1 (none)")
    return (recalled >= 0) & same_place(poses[recalled.clamp_min(0)], poses, labels, radius, max_heading_deg)


def loop_closure_labels(poses: Tensor, recent_window: int = AUTHORS_RECENT_WINDOW,
                        radius: float = AUTHORS_RADIUS_M, labels: str = "heading_free",
                        max_heading_deg: float = LABEL_HEADING_DEG) -> Tensor:
    """Pose-derived "place" labels: (N,) bool, frame b is a true revisit when some frame a at least
    ``recent_window`` older shows the same place (``same_place`` under ``labels``, within ``radius``).

    poses: (N, >=2) x, y in metres (and yaw, radians, for ``"view_overlap"``). The authors hand-set their labels
    instead (the final return stretch).
    """
    if poses is None:
        raise ValueError("loop_closure_labels needs poses")
    poses = _check_poses(poses, poses.shape[0])
    recent = admissible_pairs(poses.shape[0], None, recent_window, None)
    return (recent & true_matches(poses, labels, radius, max_heading_deg)).any(0)
