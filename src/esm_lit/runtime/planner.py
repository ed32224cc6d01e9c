"""Shortest paths on an occupancy grid: the map put to use (plain numpy / scipy, no Lightning).

A map is an (N, N) array of cells (geometry.py's egocentric map layout; any grid works). A belief map is free
where ``belief >= threshold`` (0.5); the agent, a disc of ``radius_cells`` cells centred on a cell centre, may stand
on a free cell whose disc stays clear of every non-free cell: the centre distance to the nearest non-free cell
centre (``scipy.ndimage.distance_transform_edt``, in cells) minus half a cell is at least ``radius_cells``. Moves are 8-connected, cost 1 (orthogonal) or sqrt(2) (diagonal) cells; a diagonal move needs both
orthogonal neighbours standable too (no cutting a wall's corner). Dijkstra: ``scipy.sparse.csgraph.dijkstra``.
Paths are (K, 2) int arrays of (row, col), start first; lengths are in cells.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

#: (drow, dcol) of the 8 moves
MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


def standable(belief: np.ndarray, radius_cells: float, threshold: float = 0.5) -> np.ndarray:
    """(N, M) bool: free (``belief >= threshold``) and ``edt - 0.5 >= radius_cells`` (module docstring), edt the
    distance to the nearest non-free cell centre. Cells beyond the map's border count as free."""
    free = np.asarray(belief) >= threshold
    if radius_cells <= 0 or free.all():  # (edt of an all-free map measures from a corner, not a wall)
        return free
    return free & (distance_transform_edt(free) - 0.5 >= radius_cells)


def grid_graph(ok: np.ndarray) -> csr_matrix:
    """The 8-connected graph over the cells where ``ok`` (N, M) bool; node = row * M + col, weights in cells."""
    ok = np.asarray(ok, dtype=bool)
    H, W = ok.shape
    idx = np.arange(H * W).reshape(H, W)
    src, dst, w = [], [], []
    for dr, dc in MOVES:
        r0, r1 = max(0, -dr), H - max(0, dr)
        c0, c1 = max(0, -dc), W - max(0, dc)
        a = ok[r0:r1, c0:c1] & ok[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
        if dr and dc:  # no corner cutting: both orthogonal neighbours standable
            a = a & ok[r0 + dr:r1 + dr, c0:c1] & ok[r0:r1, c0 + dc:c1 + dc]
        src.append(idx[r0:r1, c0:c1][a])
        dst.append(idx[r0 + dr:r1 + dr, c0 + dc:c1 + dc][a])
        w.append(np.full(int(a.sum()), np.sqrt(2.0) if dr and dc else 1.0))
    return csr_matrix((np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), shape=(H * W, H * W))


def distances(ok: np.ndarray, start: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(distance (N, M) in cells, inf where unreachable; predecessor node (N*M,), -9999 at the start / unreachable)
    from ``start`` (row, col) over ``ok``; the start cell is taken as standable (the agent is there)."""
    ok = np.array(ok, dtype=bool)
    ok[start] = True
    d, pred = dijkstra(grid_graph(ok), directed=True, indices=start[0] * ok.shape[1] + start[1],
                       return_predecessors=True)
    return d.reshape(ok.shape), pred


def path_to(pred: np.ndarray, shape: tuple[int, int], start: tuple[int, int], goal: tuple[int, int]
            ) -> np.ndarray | None:
    """The (K, 2) path start -> goal from ``distances``' predecessors, or None when the goal is unreachable."""
    W = shape[1]
    s, g = start[0] * W + start[1], goal[0] * W + goal[1]
    nodes = [g]
    while nodes[-1] != s:
        p = int(pred[nodes[-1]])
        if p < 0:
            return None
        nodes.append(p)
    n = np.asarray(nodes[::-1])
    return np.stack([n // W, n % W], axis=1)


def plan(ok: np.ndarray, start: tuple[int, int], goals) -> list[np.ndarray | None]:
    """Shortest paths from ``start`` to each of ``goals`` ((row, col) each) over the standable cells ``ok``."""
    _, pred = distances(ok, start)
    return [path_to(pred, ok.shape, start, tuple(g)) for g in goals]


def path_length(path: np.ndarray) -> float:
    """Length of a (K, 2) path in cells (sum of its steps' Euclidean lengths)."""
    return float(np.linalg.norm(np.diff(np.asarray(path, dtype=np.float64), axis=0), axis=1).sum())


def path_is_safe(path: np.ndarray, ok: np.ndarray) -> bool:
    """True when every cell of the path after the start, and both corner cells of each diagonal step, are
    standable in ``ok`` (the true world): executing it never brings the agent within its radius of a wall."""
    p = np.asarray(path)
    ok = np.asarray(ok, dtype=bool)
    if not ok[p[1:, 0], p[1:, 1]].all():
        return False
    a, b = p[:-1], p[1:]
    diag = (a[:, 0] != b[:, 0]) & (a[:, 1] != b[:, 1])
    return bool(ok[a[diag, 0], b[diag, 1]].all() and ok[b[diag, 0], a[diag, 1]].all())
