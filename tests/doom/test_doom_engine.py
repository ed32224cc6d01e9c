"""Real engine runs: units and start pose against the WAD's own bytes, the wall rules, driving a planned route
(the recorded pose is the engine's, within the paper's limits), and the ground truth against the engine's depth
buffer (free space seen at eye height lies inside the ground-truth free space; the agent's cell is free)."""
from __future__ import annotations

import math
import struct
from pathlib import Path

import doom_oracle as oracle
import numpy as np
import pytest

from esm_lit import geometry as geo
from esm_lit.doom import world as dw
from esm_lit.doom.drive import drive, snap_to_lattice
from esm_lit.doom.engine import Line, Sector
from esm_lit.doom.level import sight_lines, wall_lines
from esm_lit.doom.wad import read_directory
from esm_lit.episodes import episode_dirs, read_episode
from esm_lit.generation.cli import compose_config, generate
from esm_lit.sim.trajectory import Planner, TrajectorySpec

MAP01 = "doom:freedoom2.wad:MAP01"


def _things(wad: Path, level: str, kind: int) -> list[tuple[int, int, int]]:
    """(x, y, angle deg) of the things of type ``kind`` in the level's THINGS lump (Doom format, 10-byte records)."""
    _, names = read_directory(wad)
    data = wad.read_bytes()
    n, off = struct.unpack("<ii", data[4:12])
    entries = [struct.unpack("<ii8s", data[off + 16 * i:off + 16 * i + 16]) for i in range(n)]
    i = names.index(level) + 1
    assert names[i] == "THINGS"
    pos, size, _ = entries[i]
    out = []
    for k in range(size // 10):
        x, y, ang, typ, _flags = struct.unpack("<hhhhh", data[pos + 10 * k:pos + 10 * k + 10])
        if typ == kind:
            out.append((x, y, ang))
    return out


def test_units_and_start_pose_match_the_wad():
    w = dw.load_world(MAP01)
    (x, y, ang), = _things(dw.level_ref(MAP01).wad, "MAP01", 1)
    np.testing.assert_allclose(w.start_pose, [x * geo.DOOM_UNIT_M, y * geo.DOOM_UNIT_M,
                                              geo.wrap_angle(math.radians(ang))], atol=1e-6)
    assert geo.DOOM_UNIT_M == 1.0 / 32.0


def test_a_start_in_a_closet_moves_to_the_best_deathmatch_start():
    name = "doom:freedoom2.wad:MAP14"                  # player 1 starts in a closet behind a door
    own = dw.load_world(name)
    moved = dw.load_world(name, min_start_area_m2=50.0)
    assert dw.reachable_area_m2(own, 0.4) < 50.0 < dw.reachable_area_m2(moved, 0.4)
    dm = [(x * geo.DOOM_UNIT_M, y * geo.DOOM_UNIT_M) for x, y, _ in _things(dw.level_ref(name).wad, "MAP14", 11)]
    assert min(np.hypot(moved.start_pose[0] - x, moved.start_pose[1] - y) for x, y in dm) < 1e-6
    unmoved = dw.load_world(MAP01, min_start_area_m2=50.0)          # a roomy start stays
    assert unmoved.start_pose == dw.load_world(MAP01).start_pose


def test_every_blocking_line_is_a_wall():
    sectors = dw.session(dw.level_ref(MAP01), 160, 120).sectors()
    walls = {tuple(r) for r in wall_lines(sectors)}
    blocking = {(li.x1, li.y1, li.x2, li.y2) for s in sectors for li in s.lines
                if li.blocking and (li.x1, li.y1) != (li.x2, li.y2)}
    assert blocking and blocking <= walls
    reach = {tuple(r) for r in wall_lines(sectors, reachable_from=0)}
    assert reach <= walls


def _sq(x0, x1, floor, ceil, right=None):
    """A 64-unit-high strip sector [x0, x1] x [0, 64]; ``right`` = the line shared with the next sector."""
    left = Line(x0, 0, x0, 64, False)
    lines = [Line(x0, 0, x1, 0, False), Line(x0, 64, x1, 64, False), left]
    if right is not None:
        lines.append(right)
    return Sector(floor, ceil, tuple(lines))


@pytest.mark.parametrize("floor_b, ceil_b, blocking, wall, seen_at_41", [
    (16, 128, False, False, True),      # a climbable step
    (32, 128, False, True, True),       # too high to climb, below the eye: the camera looks over it
    (-64, 128, False, True, True),      # a drop: not walked, seen over
    (64, 128, False, True, False),      # a ledge above the eye
    (0, 0, False, True, False),         # a closed door
    (0, 128, True, True, False),        # flagged blocking
])
def test_wall_and_sight_rules(floor_b, ceil_b, blocking, wall, seen_at_41):
    shared = Line(64, 0, 64, 64, blocking)
    a = _sq(0, 64, 0, 128, shared)
    b = Sector(floor_b, ceil_b, (shared, Line(64, 0, 128, 0, False), Line(64, 64, 128, 64, False),
                                 Line(128, 0, 128, 64, False)))
    key = (64.0, 0.0, 64.0, 64.0)
    assert (key in {tuple(r) for r in wall_lines([a, b])}) == wall
    assert (key in {tuple(r) for r in sight_lines([a, b], 41.0)}) == (not seen_at_41)
    assert len(wall_lines([a, b])) == 6 + wall      # the six one-sided lines are always walls


def test_snap_to_lattice_keeps_the_step_limit():
    rng = np.random.default_rng(3)
    step = 0.1 / geo.DOOM_UNIT_M
    d = rng.uniform(0.0, step, 500)
    a = np.cumsum(rng.uniform(-0.2, 0.2, 500))
    plan = np.cumsum(np.stack([d * np.cos(a), d * np.sin(a)], 1), axis=0) + rng.uniform(-100, 100, 2)
    snap = snap_to_lattice(plan, step)
    assert snap.dtype.kind == "i"
    assert np.linalg.norm(np.diff(snap, axis=0), axis=1).max() <= step + 1e-9
    assert np.linalg.norm(snap - plan, axis=1).max() < 3.0          # never falls behind for good


def test_driven_pose_is_the_engines():
    w = dw.load_world(MAP01)
    poses, _ = Planner(w, TrajectorySpec(random_start=True)).plan(64, np.random.default_rng(0))
    s = dw.session(dw.level_ref(MAP01), 160, 120)
    got, frames, depth, z = drive(s, poses, (64, 64), 0.1, 10.0)
    assert frames.shape == (64, 64, 64, 3) and depth.shape == (64, 120, 160) and z.shape == (64,)
    units = got[:, :2] / geo.DOOM_UNIT_M
    np.testing.assert_allclose(units, np.round(units), atol=1e-6)   # warp: whole map units
    np.testing.assert_allclose(units, snap_to_lattice(poses[:, :2] / geo.DOOM_UNIT_M, 0.1 / geo.DOOM_UNIT_M))
    lag = np.abs(geo.wrap_angle(got[1:, 2] - poses[1:, 2]))       # turns are commanded 0.01 deg under the limit
    assert np.median(lag) < math.radians(0.01) and lag.max() < math.radians(1.0)
    geo.check_egomotion_limits(geo.deltas_from_poses(got))
    again = drive(s, got, (64, 64), 0.1, 10.0)                       # the recorded poses replay exactly
    np.testing.assert_allclose(geo.wrap_angle(again[0] - got), 0, atol=1e-3)


@pytest.fixture(scope="module")
def depth_scale():
    """The depth buffer's scale, fitted on a training level (MAP01), never a test level."""
    w = dw.load_world(MAP01)
    return oracle.calibrate(dw.session(dw.level_ref(MAP01), 160, 120), w.segments, np.asarray(w.start_pose))


def _depth_check(level: str, tmp: Path, scale, steps: int) -> float:
    out = tmp / level
    generate(compose_config(["dataset=vizdoom", f"dataset.levels=[freedoom2.wad:{level}]",
                             "dataset.episodes_per_world=1", f"dataset.steps={steps}", f"out_dir={out}",
                             "progress=false", "preview=false"]))
    ep = read_episode(episode_dirs(out, "test")[0])
    a, g = ep.arrays, ep.meta["global_map"]
    s = dw.session(dw.level_ref(f"doom:freedoom2.wad:{level}"), 160, 120)
    got, _, depth, _ = drive(s, a["pose"], (64, 64), 0.1, 10.0)
    np.testing.assert_allclose(geo.wrap_angle(got - a["pose"]), 0, atol=1e-3)
    pts = oracle.depth_free_points(a["pose"], depth, scale, float(ep.meta["sensor"]["laser"]["max_range"]))
    frac = oracle.inside_fraction(pts, a["global_free"], g["origin"], g["cell_m"])
    sensor = ep.meta["sensor"]
    local = oracle.local_inside_fraction(depth, scale, a["local_map"], float(sensor["map_extent_m"]))
    print(f"depth-inside-GT {level}: {frac:.4f} of {len(pts)} points (episode's world map); "
          f"{local:.4f} per step (current local maps)")
    assert local >= 0.95
    # the agent's own cell: free in the layout occupancy on every step
    uv = np.floor(geo.world_to_grid(a["pose"][:, :2], g["origin"], g["cell_m"])).astype(int)
    assert (a["occupancy"][uv[:, 0], uv[:, 1]] == 0).all()
    return frac


def test_depth_inside_ground_truth_one_level(tmp_path, depth_scale):
    assert _depth_check("MAP30", tmp_path, depth_scale, 48) >= 0.98


@pytest.mark.slow
@pytest.mark.parametrize("level", [f"MAP{i}" for i in range(25, 33)])
def test_depth_inside_ground_truth_test_levels(tmp_path, depth_scale, level):
    assert _depth_check(level, tmp_path, depth_scale, 256) >= 0.98


def test_scenario_wad_plays_on_freedoom2():
    ref = dw.level_ref("doom:my_way_home")
    assert not ref.iwad and ref.level == "MAP01" and ref.wad.name == "my_way_home.wad"
    w = dw.load_world("doom:my_way_home")
    assert w.kind == "doom" and w.n_boxes > 4
    x0, y0, x1, y1 = w.bounds()
    assert x0 <= w.start_pose[0] <= x1 and y0 <= w.start_pose[1] <= y1
