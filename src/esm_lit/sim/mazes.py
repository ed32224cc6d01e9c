"""Seeded braided mazes as Worlds: corridors between thick walls, loops, optional digit decals per pathway.

Layout: a grid of ``rows x cols`` cells of pitch ``corridor_width + wall_thickness`` metres; cell (i, j) (row i
from the south, column j from the west) has its centre at ``((j + 0.5) p, (i + 0.5) p)`` before the optional
rotation about the world origin. A perfect maze (randomised depth-first search) is braided: each dead end is
opened into a neighbour with probability ``braid`` (and ``extra_openings`` of the remaining inner walls are
removed), which creates loops so routes revisit places. Collinear wall pieces are merged into long boxes.
"""
from __future__ import annotations

import math

import numpy as np

from esm_lit.sim.world import Lighting, World

# direction -> (d_row, d_col); N = +y
_DIRS = {"N": (1, 0), "S": (-1, 0), "E": (0, 1), "W": (0, -1)}
_OPP = {"N": "S", "S": "N", "E": "W", "W": "E"}

DECAL_WIDTH_M = 0.8     # decal panel: 0.8 m wide, DECAL_HEIGHT_M tall, DECAL_THICKNESS_M proud of the wall face
DECAL_HEIGHT_M = 2.0
DECAL_THICKNESS_M = 0.03


class MazeGrid:
    """Which walls stand. ``h[i, j]``: the wall on the line y = i p between cells (i-1, j) and (i, j), i in 0..rows;
    ``v[i, j]``: the wall on x = j p between cells (i, j-1) and (i, j), j in 0..cols."""

    def __init__(self, rows: int, cols: int):
        self.rows, self.cols = rows, cols
        self.h = np.ones((rows + 1, cols), dtype=bool)
        self.v = np.ones((rows, cols + 1), dtype=bool)

    def is_open(self, i: int, j: int, d: str) -> bool:
        if d == "N":
            return not self.h[i + 1, j]
        if d == "S":
            return not self.h[i, j]
        if d == "E":
            return not self.v[i, j + 1]
        return not self.v[i, j]

    def set_wall(self, i: int, j: int, d: str, present: bool) -> None:
        if d == "N":
            self.h[i + 1, j] = present
        elif d == "S":
            self.h[i, j] = present
        elif d == "E":
            self.v[i, j + 1] = present
        else:
            self.v[i, j] = present

    def inside(self, i: int, j: int) -> bool:
        return 0 <= i < self.rows and 0 <= j < self.cols

    def openings(self, i: int, j: int) -> list[str]:
        return [d for d in "NSEW" if self.is_open(i, j, d)]


def carve_maze(rows: int, cols: int, rng: np.random.Generator, braid: float, extra_openings: float) -> MazeGrid:
    """A perfect maze by iterative randomised DFS, then braided (dead ends opened) and perforated."""
    g = MazeGrid(rows, cols)
    seen = np.zeros((rows, cols), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        i, j = stack[-1]
        nbrs = [d for d in "NSEW" if g.inside(i + _DIRS[d][0], j + _DIRS[d][1])
                and not seen[i + _DIRS[d][0], j + _DIRS[d][1]]]
        if not nbrs:
            stack.pop()
            continue
        d = nbrs[int(rng.integers(len(nbrs)))]
        g.set_wall(i, j, d, False)
        ni, nj = i + _DIRS[d][0], j + _DIRS[d][1]
        seen[ni, nj] = True
        stack.append((ni, nj))
    # braid: open dead ends (prefer opening into another dead end)
    for i in range(rows):
        for j in range(cols):
            if len(g.openings(i, j)) != 1 or rng.uniform() >= braid:
                continue
            closed = [d for d in "NSEW" if not g.is_open(i, j, d) and g.inside(i + _DIRS[d][0], j + _DIRS[d][1])]
            dead = [d for d in closed if len(g.openings(i + _DIRS[d][0], j + _DIRS[d][1])) == 1]
            pool = dead or closed
            if pool:
                g.set_wall(i, j, pool[int(rng.integers(len(pool)))], False)
    if extra_openings > 0:
        inner = [(i, j, "N") for i in range(rows - 1) for j in range(cols) if g.h[i + 1, j]]
        inner += [(i, j, "E") for i in range(rows) for j in range(cols - 1) if g.v[i, j + 1]]
        for k in np.nonzero(rng.uniform(size=len(inner)) < extra_openings)[0]:
            g.set_wall(*inner[k], False)
    return g


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True in a 1-D bool array as (start, stop) index pairs."""
    out, start = [], None
    for k, f in enumerate(list(flags) + [False]):
        if f and start is None:
            start = k
        elif not f and start is not None:
            out.append((start, k))
            start = None
    return out


def wall_segments(g: MazeGrid, pitch: float, thickness: float) -> np.ndarray:
    """Merged wall centre lines (S, 4), each extended by thickness/2 at both ends so corners close."""
    e = thickness / 2.0
    segs = []
    for i in range(g.rows + 1):
        for a, b in _runs(g.h[i]):
            segs.append((a * pitch - e, i * pitch, b * pitch + e, i * pitch))
    for j in range(g.cols + 1):
        for a, b in _runs(g.v[:, j]):
            segs.append((j * pitch, a * pitch - e, j * pitch, b * pitch + e))
    return np.asarray(segs, dtype=np.float64)


def chamfer_segments(g: MazeGrid, pitch: float, thickness: float, rng: np.random.Generator,
                     fraction: float) -> np.ndarray:
    """Diagonal (45 degree) walls across the outer corner of a fraction of the L-turn cells: (K, 4)."""
    segs = []
    a = 0.45 * (pitch - thickness)
    for i in range(g.rows):
        for j in range(g.cols):
            op = g.openings(i, j)
            if len(op) != 2 or set(op) in ({"N", "S"}, {"E", "W"}) or rng.uniform() >= fraction:
                continue
            sx = -1 if "E" in op else 1       # the outer corner lies away from both openings
            sy = -1 if "N" in op else 1
            cx = (j + 0.5) * pitch + sx * (pitch - thickness) / 2.0
            cy = (i + 0.5) * pitch + sy * (pitch - thickness) / 2.0
            segs.append((cx - sx * a, cy, cx, cy - sy * a))
    return np.asarray(segs, dtype=np.float64).reshape(-1, 4)


def pathways(g: MazeGrid) -> list[list[tuple[int, int]]]:
    """Maximal chains of corridor cells (exactly two openings) in row-major order of their first cell; cells with
    another number of openings (junctions, dead ends) end a chain."""
    deg2 = {(i, j) for i in range(g.rows) for j in range(g.cols) if len(g.openings(i, j)) == 2}
    done: set[tuple[int, int]] = set()
    chains = []
    for start in sorted(deg2):
        if start in done:
            continue
        done.add(start)
        sides = []
        for d in g.openings(*start):            # grow both ways from the first cell
            side, cur = [], start
            while True:
                nxt = (cur[0] + _DIRS[d][0], cur[1] + _DIRS[d][1])
                if nxt not in deg2 or nxt in done:
                    break
                side.append(nxt)
                done.add(nxt)
                d = [o for o in g.openings(*nxt) if o != _OPP[d]][0]
                cur = nxt
            sides.append(side)
        chain = sides[0][::-1] + [start] + sides[1]
        chains.append(chain)
    return chains


def decal_panels(g: MazeGrid, pitch: float, thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """One digit panel per pathway on a closed wall of its middle cell: (segments (K, 4), ids (K,) = 0..K-1)."""
    segs, ids = [], []
    off = pitch / 2.0 - thickness / 2.0 - DECAL_THICKNESS_M / 2.0
    w = DECAL_WIDTH_M / 2.0
    for pid, chain in enumerate(pathways(g)):
        i, j = chain[len(chain) // 2]
        closed = [d for d in "ENWS" if not g.is_open(i, j, d)]
        d = closed[0]
        cx, cy = (j + 0.5) * pitch, (i + 0.5) * pitch
        if d in "EW":
            x = cx + (off if d == "E" else -off)
            segs.append((x, cy - w, x, cy + w))
        else:
            y = cy + (off if d == "N" else -off)
            segs.append((cx - w, y, cx + w, y))
        ids.append(pid)
    return np.asarray(segs, dtype=np.float64).reshape(-1, 4), np.asarray(ids, dtype=np.int32)


def _rotate(segs: np.ndarray, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    p = segs.reshape(-1, 2)
    return np.stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]], axis=1).reshape(-1, 4)


def make_maze(seed: int, rows: int = 8, cols: int = 8, corridor_width: float = 1.5, *,
              wall_thickness: float = 0.25, wall_height: float = 2.8, braid: float = 0.6,
              extra_openings: float = 0.0, chamfer: float = 0.0, rotate_deg: float = 0.0,
              textures: tuple[str, ...] = ("brick",), lighting: Lighting | None = None,
              floor_texture: str = "concrete", digits: bool = False, name: str | None = None) -> World:
    """A braided maze World; the same arguments give the same World bit for bit.

    corridor_width: free width between wall faces (m); wall_thickness, wall_height (m); braid: probability of
    opening each dead end; extra_openings: fraction of the remaining inner walls removed; chamfer: fraction of
    L-turns that get a diagonal wall across the outer corner (non-axis-aligned walls); rotate_deg: rotates the
    whole maze about the origin; textures: names (sim/textures.py), one drawn per merged wall; digits: add one
    visual-only digit panel (``decal`` = pathway id, ``blocks_laser=False``) per pathway.
    start_pose: the centre of cell (0, 0), facing its first opening.
    """
    for key, val, lo in (("rows", rows, 2), ("cols", cols, 2)):
        if int(val) != val or val < lo:
            raise ValueError(f"make_maze: {key} must be an integer >= {lo}, got {val!r}")
    for key, val in (("corridor_width", corridor_width), ("wall_thickness", wall_thickness),
                     ("wall_height", wall_height)):
        if not val > 0:
            raise ValueError(f"make_maze: {key} must be positive, got {val!r}")
    for key, val in (("braid", braid), ("extra_openings", extra_openings), ("chamfer", chamfer)):
        if not 0.0 <= val <= 1.0:
            raise ValueError(f"make_maze: {key} must be in [0, 1], got {val!r}")
    if not textures:
        raise ValueError("make_maze: textures must name at least one texture")
    rng = np.random.default_rng(seed)
    pitch = corridor_width + wall_thickness
    g = carve_maze(int(rows), int(cols), rng, braid, extra_openings)
    walls = wall_segments(g, pitch, wall_thickness)
    tex = rng.integers(len(textures), size=len(walls)).astype(np.int32)
    diag = chamfer_segments(g, pitch, wall_thickness, rng, chamfer) if chamfer > 0 else np.zeros((0, 4))
    segs = np.concatenate([walls, diag])
    tex = np.concatenate([tex, rng.integers(len(textures), size=len(diag)).astype(np.int32)])
    thick = np.full(len(segs), wall_thickness)
    height = np.full(len(segs), wall_height)
    decal = np.full(len(segs), -1, np.int32)
    laser = np.ones(len(segs), bool)
    if digits:
        dsegs, ids = decal_panels(g, pitch, wall_thickness)
        segs = np.concatenate([segs, dsegs])
        tex = np.concatenate([tex, np.zeros(len(ids), np.int32)])
        thick = np.concatenate([thick, np.full(len(ids), DECAL_THICKNESS_M)])
        height = np.concatenate([height, np.full(len(ids), min(DECAL_HEIGHT_M, wall_height))])
        decal = np.concatenate([decal, ids])
        laser = np.concatenate([laser, np.zeros(len(ids), bool)])
    d0 = g.openings(0, 0)[0]
    heading = {"E": 0.0, "N": math.pi / 2, "W": math.pi, "S": -math.pi / 2}[d0] + math.radians(rotate_deg)
    start = _rotate(np.array([[pitch / 2, pitch / 2, 0.0, 0.0]]), rotate_deg)[0, :2]
    if rotate_deg:
        segs = _rotate(segs, rotate_deg)
    return World(name=name or f"maze:seed={seed}", segments=segs, thickness=thick, height=height, texture=tex,
                 decal=decal, blocks_laser=laser, textures=list(textures), lighting=lighting or Lighting(),
                 kind="maze", seed=int(seed),
                 start_pose=(float(start[0]), float(start[1]), float(math.atan2(math.sin(heading), math.cos(heading)))),
                 floor_texture=floor_texture, ceiling_height=0.0)
