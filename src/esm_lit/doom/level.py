"""A Doom level's sectors -> the walls of an esm_lit World (metres) and its free space.

What is a wall (a line the agent can neither pass nor see past at the laser's height):

* a one-sided line (it bounds a single sector);
* a line the engine flags as blocking (ML_BLOCKING, BLOCKEVERYTHING, BLOCK_PLAYERS);
* a two-sided line whose floors differ by more than ``MAX_STEP_UNITS`` (24: more than the player can climb; a
  drop that high is a wall too, the agent never falls), or whose opening (lowest ceiling - highest floor) is under
  ``PLAYER_HEIGHT_UNITS`` (56: closed doors, raised lifts' shafts, low gaps).

Only the walls around the space reachable from the start (sectors joined by non-wall lines) make the World.
Sectors are taken as they are at the level's start (doors closed, lifts up); the agent teleports and never
triggers a line, so they stay that way. Walls are boxes ``WALL_THICKNESS_M`` thick and ``WALL_HEIGHT_M`` tall (only
their footprint matters: the engine renders the frames).
"""
from __future__ import annotations

import numpy as np

from esm_lit import geometry as geo
from esm_lit.doom.engine import Sector
from esm_lit.doom.wad import LevelRef
from esm_lit.sim.world import World
from esm_lit.source_data import SourceDataError

MAX_STEP_UNITS = 24.0
PLAYER_HEIGHT_UNITS = 56.0
WALL_THICKNESS_M = 0.05
WALL_HEIGHT_M = 3.0


def line_table(sectors: list[Sector]) -> dict[tuple, tuple[bool, list[int]]]:
    """{(x1, y1, x2, y2): (blocking, indices of the sectors it bounds)} over the level's non-degenerate lines."""
    by_line: dict[tuple, list] = {}
    for i, s in enumerate(sectors):
        for li in s.lines:
            if (li.x1, li.y1) == (li.x2, li.y2):
                continue
            entry = by_line.setdefault((li.x1, li.y1, li.x2, li.y2), [False, []])
            entry[0] = entry[0] or li.blocking
            if i not in entry[1]:
                entry[1].append(i)
    return {k: (v[0], v[1]) for k, v in by_line.items()}


def _is_wall(sectors: list[Sector], blocking: bool, secs: list[int]) -> bool:
    if len(secs) != 2 or blocking:
        return True
    a, b = sectors[secs[0]], sectors[secs[1]]
    opening = min(a.ceiling, b.ceiling) - max(a.floor, b.floor)
    return abs(a.floor - b.floor) > MAX_STEP_UNITS or opening < PLAYER_HEIGHT_UNITS


def wall_lines(sectors: list[Sector], reachable_from: int | None = None) -> np.ndarray:
    """(L, 4) wall lines x1, y1, x2, y2 in map units (the rules of the module docstring); with
    ``reachable_from`` (a sector index) only the walls of the sectors reachable from it through non-wall lines
    (they enclose that space completely, so they are all the walls an agent there can meet or see at laser height).
    """
    table = line_table(sectors)
    wall = {k: _is_wall(sectors, b, secs) for k, (b, secs) in table.items()}
    keep = None
    if reachable_from is not None:
        nbr: dict[int, set] = {}
        for k, (_, secs) in table.items():
            if not wall[k]:
                nbr.setdefault(secs[0], set()).add(secs[1])
                nbr.setdefault(secs[1], set()).add(secs[0])
        keep, todo = {reachable_from}, [reachable_from]
        while todo:
            for j in nbr.get(todo.pop(), ()):
                if j not in keep:
                    keep.add(j)
                    todo.append(j)
    out = [k for k, (_, secs) in table.items() if wall[k] and (keep is None or keep & set(secs))]
    return np.asarray(out, np.float64).reshape(-1, 4)


def sight_lines(sectors: list[Sector], z_units: float, table: dict | None = None) -> np.ndarray:
    """(L, 4) lines (map units) that stop a horizontal ray at absolute height ``z_units``: walls for the laser.
    One-sided and blocking-flagged lines, and two-sided lines whose higher floor is above ``z_units`` or whose lower
    ceiling is below it (the ray looks over lower floors and drops, under higher ceilings). ``table``: the
    level's ``line_table`` when already built."""
    out = []
    for k, (blocking, secs) in (table or line_table(sectors)).items():
        if len(secs) != 2 or blocking:
            out.append(k)
            continue
        a, b = sectors[secs[0]], sectors[secs[1]]
        if max(a.floor, b.floor) > z_units or min(a.ceiling, b.ceiling) < z_units:
            out.append(k)
    return np.asarray(out, np.float64).reshape(-1, 4)


def _inside(sector: Sector, x: float, y: float) -> bool:
    """Even-odd test of map point (x, y) against a sector's lines (sectors may have holes)."""
    inside = False
    for li in sector.lines:
        if (li.y1 > y) != (li.y2 > y):
            xc = li.x1 + (y - li.y1) * (li.x2 - li.x1) / (li.y2 - li.y1)
            if xc > x:
                inside = not inside
    return inside


def sector_at(sectors: list[Sector], x: float, y: float) -> int | None:
    """Index of the innermost sector holding map point (x, y) (the fewest lines among those that hold it)."""
    hits = [i for i, s in enumerate(sectors) if _inside(s, x, y)]
    return min(hits, key=lambda i: len(sectors[i].lines)) if hits else None


def wall_distance_m(walls_units: np.ndarray, xy_m: np.ndarray) -> float:
    """Distance (m) from a world point (2,) to the nearest wall line."""
    seg = walls_units * geo.DOOM_UNIT_M
    p0, d = seg[:, :2], seg[:, 2:] - seg[:, :2]
    t = np.clip(np.einsum("ij,ij->i", xy_m - p0, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0.0, 1.0)
    return float(np.min(np.linalg.norm(p0 + t[:, None] * d - xy_m, axis=1)))


def check_start(ref: LevelRef, sectors: list[Sector], walls_units: np.ndarray, start: np.ndarray,
                clearance_m: float) -> None:
    """SourceDataError naming the level when the start pose (m, m, rad) is not in free space: outside every sector,
    in a sector the player cannot stand in, or within ``clearance_m`` of a wall."""
    x, y = float(start[0]) / geo.DOOM_UNIT_M, float(start[1]) / geo.DOOM_UNIT_M
    i = sector_at(sectors, x, y)
    where = f"start ({start[0]:.2f}, {start[1]:.2f}) m = ({x:.0f}, {y:.0f}) map units"
    if i is None:
        raise SourceDataError(f"{ref.wad}: level {ref.level}: {where} is outside the level (in no sector)")
    s = sectors[i]
    if s.ceiling - s.floor < PLAYER_HEIGHT_UNITS:
        raise SourceDataError(f"{ref.wad}: level {ref.level}: {where} is in a sector {s.ceiling - s.floor:.0f} "
                              f"units high (under {PLAYER_HEIGHT_UNITS:.0f}): not free space")
    dist = wall_distance_m(walls_units, np.asarray(start[:2], np.float64))
    if dist < clearance_m:
        raise SourceDataError(f"{ref.wad}: level {ref.level}: {where} is {dist:.2f} m from a wall, under "
                              f"dataset.trajectory.clearance={clearance_m} m: not free space")


def level_world(ref: LevelRef, sectors: list[Sector], start: np.ndarray, name: str,
                clearance_m: float = 0.0) -> World:
    """The World of a level: the walls around the space reachable from the start pose (m, m, rad) as boxes (m),
    ``kind='doom'``. SourceDataError naming the level when it has no walls or the start is not in free space."""
    if len(wall_lines(sectors)) == 0:
        raise SourceDataError(f"{ref.wad}: level {ref.level} has no blocking lines (none one-sided, flagged "
                              f"blocking or impassable): no walls to map")
    check_start(ref, sectors, wall_lines(sectors), start, clearance_m)
    i = sector_at(sectors, float(start[0]) / geo.DOOM_UNIT_M, float(start[1]) / geo.DOOM_UNIT_M)
    walls = wall_lines(sectors, reachable_from=i)
    return World(name=name, segments=walls * geo.DOOM_UNIT_M, thickness=WALL_THICKNESS_M, height=WALL_HEIGHT_M,
                 texture=0, decal=-1, blocks_laser=True, kind="doom",
                 start_pose=(float(start[0]), float(start[1]), float(start[2])), floor_texture="",
                 ceiling_texture="")
