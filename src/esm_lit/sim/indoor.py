"""Seeded office-like floors as Worlds (stand-ins for the paper's 2D3DS areas).

Layout of a ``length x depth`` floor (metres, world x east, y north, lower-left corner at the origin), from south
to north: a band of rooms, corridor A, a middle band of rooms, corridor B, a band of rooms. Two short corridors at
the west and east ends join A and B, so the corridors form a ring around the middle band. Every room has a door
onto a corridor; some neighbouring rooms share an inner door (more loops). Rooms get furniture: tables lower than
the camera (0.72-0.76 m, some rotated) and cabinets taller than it (1.8-2.1 m) against a wall, kept clear of the
doors. Walls reach the ceiling (``ceiling_height = wall_height``).
"""
from __future__ import annotations

import math

import numpy as np

from esm_lit.sim.world import Lighting, World

DOOR_WIDTH_M = 1.0
TABLE_HEIGHT_RANGE = (0.72, 0.76)
CABINET_HEIGHT_RANGE = (1.8, 2.1)


class _Builder:
    """Accumulates boxes: centre line, thickness, height, texture index."""

    def __init__(self):
        self.segs, self.thick, self.height, self.tex = [], [], [], []

    def box(self, seg, thickness, height, tex):
        self.segs.append(seg)
        self.thick.append(thickness)
        self.height.append(height)
        self.tex.append(tex)

    def wall(self, p0, p1, gaps, thickness, height, tex):
        """An axis-aligned wall p0 -> p1 with door gaps [(a, b)] in metres from p0; ends grown by thickness/2."""
        (x0, y0), (x1, y1) = p0, p1
        length = math.hypot(x1 - x0, y1 - y0)
        ux, uy = (x1 - x0) / length, (y1 - y0) / length
        e = thickness / 2.0
        cuts = [(-e, -e)] + sorted(gaps) + [(length + e, length + e)]
        for (_, a), (b, _) in zip(cuts[:-1], cuts[1:]):
            if b - a > 1e-6:
                self.box((x0 + ux * a, y0 + uy * a, x0 + ux * b, y0 + uy * b), thickness, height, tex)


def _split(rng, lo: float, hi: float, wmin: float, wmax: float) -> list[float]:
    """Cut [lo, hi] into pieces of width in about [wmin, wmax]; returns the cut positions including lo and hi."""
    cuts = [lo]
    while hi - cuts[-1] > wmax:
        cuts.append(cuts[-1] + float(rng.uniform(wmin, wmax)))
    if hi - cuts[-1] < wmin and len(cuts) > 1:
        cuts.pop()
    return cuts + [hi]


def _door(rng, a: float, b: float) -> tuple[float, float]:
    """A door gap inside [a, b] (metres along a wall), at least 0.3 m from both ends."""
    c = float(rng.uniform(a + 0.3 + DOOR_WIDTH_M / 2, b - 0.3 - DOOR_WIDTH_M / 2))
    return (c - DOOR_WIDTH_M / 2, c + DOOR_WIDTH_M / 2)


def _furnish(b: _Builder, rng, room, doors, wall_t, tex_table, tex_cab, density):
    """Tables and cabinets in room (x0, y0, x1, y1); doors: list of door centres (x, y) to keep clear."""
    x0, y0, x1, y1 = room
    placed: list[tuple[float, float, float]] = []        # (cx, cy, radius) of placed furniture
    keep_out = [(dx, dy, 1.3) for dx, dy in doors]
    free = lambda cx, cy, rad, gap: all(math.hypot(cx - px, cy - py) > rad + pr + gap for px, py, pr in placed) \
        and all(math.hypot(cx - kx, cy - ky) > rad + kr for kx, ky, kr in keep_out)
    inner = 0.9 + wall_t / 2                             # tables leave a walkway to the walls
    n_tables = int(rng.poisson(density * (x1 - x0) * (y1 - y0) / 10.0))
    for _ in range(n_tables * 8):
        if n_tables == 0:
            break
        L, T = float(rng.uniform(1.2, 1.6)), float(rng.uniform(0.7, 0.8))
        rad = math.hypot(L, T) / 2
        if x1 - x0 < 2 * (inner + rad) or y1 - y0 < 2 * (inner + rad):
            break
        cx, cy = float(rng.uniform(x0 + inner + rad, x1 - inner - rad)), float(rng.uniform(y0 + inner + rad,
                                                                                          y1 - inner - rad))
        if not free(cx, cy, rad, 0.8):
            continue
        ang = float(rng.choice([0.0, math.pi / 2, rng.uniform(0, math.pi)]))
        dx, dy = math.cos(ang) * L / 2, math.sin(ang) * L / 2
        b.box((cx - dx, cy - dy, cx + dx, cy + dy), T, float(rng.uniform(*TABLE_HEIGHT_RANGE)), tex_table)
        placed.append((cx, cy, rad))
        n_tables -= 1
    for _ in range(int(rng.integers(0, 3)) * 6):
        L, T = float(rng.uniform(0.8, 1.2)), 0.45
        side = int(rng.integers(4))
        off = wall_t / 2 + T / 2 + 0.02
        if side in (0, 1):                                # against the south / north wall, along x
            if x1 - x0 < L + 0.6:
                continue
            cx = float(rng.uniform(x0 + 0.3 + L / 2, x1 - 0.3 - L / 2))
            cy = y0 + off if side == 0 else y1 - off
            seg = (cx - L / 2, cy, cx + L / 2, cy)
        else:
            if y1 - y0 < L + 0.6:
                continue
            cy = float(rng.uniform(y0 + 0.3 + L / 2, y1 - 0.3 - L / 2))
            cx = x0 + off if side == 2 else x1 - off
            seg = (cx, cy - L / 2, cx, cy + L / 2)
        rad = L / 2
        if not free(cx, cy, rad, 0.7):
            continue
        b.box(seg, T, float(rng.uniform(*CABINET_HEIGHT_RANGE)), tex_cab)
        placed.append((cx, cy, rad))


def make_indoor(seed: int, length: float = 30.0, depth: float = 20.0, *, corridor_width: float = 1.8,
                wall_thickness: float = 0.15, wall_height: float = 2.8, room_width: tuple[float, float] = (3.0, 6.0),
                inner_doors: float = 0.4, furniture: float = 1.0,
                textures: tuple[str, ...] = ("plaster", "plaster_blue", "wood_light", "wood", "metal"),
                floor_texture: str = "carpet", ceiling_texture: str = "tiles", lighting: Lighting | None = None,
                name: str | None = None) -> World:
    """An office floor World; the same arguments give the same World bit for bit.

    length, depth: floor size (m); corridor_width (m); room_width: (min, max) room width along the corridors (m);
    inner_doors: probability that two neighbouring rooms share a door; furniture: expected tables per 10 m^2
    of room (cabinets: 0-2 per room); textures: the first ``len - 2`` name the walls (one per room band and
    corridor), the last two the tables and the cabinets.
    start_pose: in corridor A at the middle of the floor, facing east.
    """
    cw, t = corridor_width, wall_thickness
    if len(textures) < 3:
        raise ValueError("make_indoor: textures needs at least 3 names (walls..., table, cabinet)")
    band = (depth - 2 * cw) / 3.0
    if band < 2.5 or length < 4 * cw + 2 * room_width[1]:
        raise ValueError(f"make_indoor: floor {length} x {depth} m is too small for corridors of {cw} m and rooms "
                         f"of {room_width} m")
    for key, val in (("inner_doors", inner_doors),):
        if not 0.0 <= val <= 1.0:
            raise ValueError(f"make_indoor: {key} must be in [0, 1], got {val!r}")
    if furniture < 0:
        raise ValueError(f"make_indoor: furniture must be >= 0, got {furniture!r}")
    rng = np.random.default_rng(seed)
    n_wall_tex = len(textures) - 2
    tex_table, tex_cab = len(textures) - 2, len(textures) - 1
    wtex = lambda: int(rng.integers(n_wall_tex))
    b = _Builder()
    h = wall_height
    ya0, ya1 = band, band + cw                    # corridor A
    yb0, yb1 = 2 * band + cw, 2 * band + 2 * cw   # corridor B
    # outer walls
    outer = wtex()
    for p0, p1 in (((0, 0), (length, 0)), ((length, 0), (length, depth)), ((length, depth), (0, depth)),
                   ((0, depth), (0, 0))):
        b.wall(p0, p1, [], t, h, outer)
    rooms, furnish_jobs = [], []
    # bands: (y0, y1, x0, x1, walls with doors: list of (y_line, side) the room doors may open onto)
    bands = [(0.0, ya0, 0.0, length, [ya0]), (ya1, yb0, cw, length - cw, [ya1, yb0]), (yb1, depth, 0.0, length, [yb1])]
    corridor_lines: dict[float, list[tuple[float, float]]] = {ya0: [], ya1: [], yb0: [], yb1: []}
    for (y0, y1, x0, x1, lines) in bands:
        cuts = _split(rng, x0, x1, *room_width)
        tex_band = wtex()
        for k in range(len(cuts) - 1):
            rx0, rx1 = cuts[k], cuts[k + 1]
            doors = []
            opts = list(lines)
            chosen = [opts[int(rng.integers(len(opts)))]]
            if len(opts) == 2 and rng.uniform() < 0.3:
                chosen = opts
            for yl in chosen:
                g = _door(rng, rx0, rx1)
                corridor_lines[yl].append(g)
                doors.append(((g[0] + g[1]) / 2, yl))
            if k > 0:                              # partition wall to the previous room, maybe with a door
                gaps = []
                if rng.uniform() < inner_doors:
                    g = _door(rng, y0, y1)
                    gaps.append((g[0] - y0, g[1] - y0))
                    yc = (g[0] + g[1]) / 2
                    doors.append((rx0, yc))
                    furnish_jobs[-1][1].append((rx0, yc))
                b.wall((rx0, y0), (rx0, y1), gaps, t, h, tex_band)
            rooms.append((rx0, y0, rx1, y1))
            furnish_jobs.append(((rx0, y0, rx1, y1), doors))
    # corridor-side walls with the doors cut into them
    b.wall((0, ya0), (length, ya0), corridor_lines[ya0], t, h, wtex())
    b.wall((0, yb1), (length, yb1), corridor_lines[yb1], t, h, wtex())
    b.wall((cw, ya1), (length - cw, ya1), [(a - cw, c - cw) for a, c in corridor_lines[ya1]], t, h, wtex())
    b.wall((cw, yb0), (length - cw, yb0), [(a - cw, c - cw) for a, c in corridor_lines[yb0]], t, h, wtex())
    b.wall((cw, ya1), (cw, yb0), [], t, h, wtex())
    b.wall((length - cw, ya1), (length - cw, yb0), [], t, h, wtex())
    for room, doors in furnish_jobs:
        _furnish(b, rng, room, doors, t, tex_table, tex_cab, furniture)
    n = len(b.segs)
    return World(name=name or f"indoor:seed={seed}", segments=np.asarray(b.segs), thickness=np.asarray(b.thick),
                 height=np.asarray(b.height), texture=np.asarray(b.tex, np.int32), decal=np.full(n, -1, np.int32),
                 blocks_laser=np.ones(n, bool), textures=list(textures), lighting=lighting or Lighting(),
                 kind="indoor", seed=int(seed), start_pose=(length / 2.0, (ya0 + ya1) / 2.0, 0.0),
                 floor_texture=floor_texture, ceiling_texture=ceiling_texture, ceiling_height=float(wall_height))
