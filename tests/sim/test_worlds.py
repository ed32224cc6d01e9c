"""World generators, registry and free-space grids, against independent oracles (analytic geometry, graph
duality, scipy labelling)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from esm_lit.geometry import world_grid_cell_centres, world_to_grid
from esm_lit.sim.indoor import CABINET_HEIGHT_RANGE, TABLE_HEIGHT_RANGE, make_indoor
from esm_lit.sim.mazes import carve_maze, make_maze
from esm_lit.sim.occupancy import free_mask, occupancy_grid, reachable_mask
from esm_lit.sim.presets import get_world, list_worlds, world_split
from esm_lit.sim.textures import decal_texture, make_texture, mip_stack, texture_kinds
from esm_lit.sim.world import World


def _box_distance(world: World, pts: np.ndarray) -> np.ndarray:
    """Oracle: exact distance from points (N, 2) to the nearest box footprint (oriented rectangles), 0 inside."""
    p0, p1 = world.segments[:, :2], world.segments[:, 2:]
    d = p1 - p0
    L = np.linalg.norm(d, axis=1)
    u = np.where(L[:, None] > 0, d / np.maximum(L, 1e-12)[:, None], [1.0, 0.0])
    half_len = np.where(L > 0, L / 2, world.thickness / 2)
    c = (p0 + p1) / 2
    rel = pts[:, None, :] - c[None]
    a = np.abs((rel * u[None]).sum(-1)) - half_len[None]
    b = np.abs(rel[..., 0] * -u[None, :, 1] + rel[..., 1] * u[None, :, 0]) - world.thickness[None] / 2
    out = np.hypot(np.maximum(a, 0), np.maximum(b, 0)) + np.minimum(np.maximum(a, b), 0)
    return np.maximum(out, 0).min(axis=1)


def _holes(mask: np.ndarray) -> int:
    """Bounded components of the complement (8-connected): loops of a 4-connected free region."""
    lab, n = ndimage.label(~mask, structure=np.ones((3, 3)))
    border = set(np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]])))
    return len(set(range(1, n + 1)) - border)


# ---------------------------------------------------------------------------------------------------------------
def test_same_seed_same_world_different_seed_different_world():
    assert make_maze(7, digits=True).fingerprint() == make_maze(7, digits=True).fingerprint()
    assert make_maze(7).fingerprint() != make_maze(8).fingerprint()
    assert make_indoor(3).fingerprint() == make_indoor(3).fingerprint()
    assert make_indoor(3).fingerprint() != make_indoor(4).fingerprint()
    assert get_world("maze:seed=9,rows=5").fingerprint() == make_maze(9, rows=5, name="x").fingerprint()


def test_presets_are_deterministic_and_all_different():
    names = list_worlds()
    assert {f"maze{k}" for k in range(1, 9)} <= set(names) and {f"indoor{k}" for k in range(1, 7)} <= set(names)
    assert {f"maze{k}_digits" for k in range(1, 9)} <= set(names)
    prints = [get_world(n).fingerprint() for n in names]
    assert prints == [get_world(n).fingerprint() for n in names]
    assert len(set(prints)) == len(names)
    # the base mazes differ in geometry, not only appearance
    geoms = {get_world(f"maze{k}").segments.tobytes() for k in range(1, 9)}
    assert len(geoms) == 8
    assert len({tuple(get_world(f"maze{k}").textures) for k in range(1, 9)}) >= 6
    assert len({repr(get_world(f"maze{k}").lighting) for k in range(1, 9)}) >= 6


def test_registry_errors_name_the_problem():
    with pytest.raises(ValueError, match=r"unknown world 'maze9'.*maze1.*indoor6"):
        get_world("maze9")
    with pytest.raises(ValueError, match="indoor1_digits"):
        get_world("indoor1_digits")
    with pytest.raises(ValueError, match="foo=2"):
        get_world("maze:seed=1,foo=2")
    with pytest.raises(ValueError, match="seed=<int>"):
        get_world("maze:rows=4")
    with pytest.raises(ValueError, match="rows"):
        get_world("maze:seed=1,rows=abc")
    with pytest.raises(ValueError, match="unknown world"):
        world_split("nowhere")


def test_splits_follow_the_paper():
    assert [world_split(f"maze{k}") for k in range(1, 9)] == ["train"] * 4 + ["val"] + ["test"] * 3
    assert world_split("maze6_digits") == "test"
    assert [world_split(f"indoor{k}") for k in range(1, 7)] == ["train"] * 4 + ["test", "train"]
    assert world_split("maze:seed=3") == "train"


@pytest.mark.parametrize("seed,braid", [(1, 0.0), (2, 0.6), (3, 1.0)])
def test_maze_free_space_is_connected_and_its_loops_match_the_cell_graph(seed, braid):
    rows, cols, cw, t = 5, 6, 1.4, 0.25
    w = make_maze(seed, rows, cols, cw, wall_thickness=t, braid=braid)
    cell = 0.05
    fm = free_mask(w, cell, clearance=0.25)
    lab, n = ndimage.label(fm.mask)
    assert n == 2                                   # inside the maze and outside the outer wall
    reach = reachable_mask(w, cell, 0.25)
    p = cw + t
    centres = np.array([((j + 0.5) * p, (i + 0.5) * p) for i in range(rows) for j in range(cols)])
    r, c = np.floor(world_to_grid(centres, reach.origin, cell)).astype(int).T
    assert reach.mask[r, c].all()                   # every corridor cell is reachable from the start
    # planar duality: independent cycles of the cell graph = wall islands + open grid points
    g = carve_maze(rows, cols, np.random.default_rng(seed), braid, 0.0)
    openings = (~g.h[1:-1]).sum() + (~g.v[:, 1:-1]).sum()
    cycle_rank = openings - rows * cols + 1
    free_points = sum(1 for i in range(1, rows) for j in range(1, cols)
                      if not (g.h[i, j - 1] or g.h[i, j] or g.v[i - 1, j] or g.v[i, j]))
    assert _holes(reach.mask) == cycle_rank - free_points
    if braid == 0.0:
        assert cycle_rank == 0
    else:
        assert cycle_rank >= 2                      # routes can revisit places


def test_maze_dimensions_and_digit_panels():
    w = get_world("maze6_digits")
    walls = w.blocks_laser
    assert np.all((w.thickness[walls] >= 0.2) & (w.thickness[walls] <= 0.3))
    assert np.all((w.height[walls] >= 2.5) & (w.height[walls] <= 3.0))
    ids = w.decal[w.decal >= 0]
    assert len(ids) >= 5 and len(np.unique(ids)) == len(ids)            # unique per pathway
    panels = w.decal >= 0
    assert not w.blocks_laser[panels].any()                              # visual only
    centres = (w.segments[panels, :2] + w.segments[panels, 2:]) / 2
    plain = World("walls", w.segments[walls], w.thickness[walls], w.height[walls], 0, -1, True)
    assert np.all(_box_distance(plain, centres) < 0.05)                  # mounted on a wall face
    assert get_world("maze6").segments.shape[0] == int(walls.sum())


def test_maze7_has_oblique_walls():
    d = get_world("maze7").segments
    ang = np.degrees(np.arctan2(d[:, 3] - d[:, 1], d[:, 2] - d[:, 0])) % 90.0
    assert np.any((ang > 1.0) & (ang < 89.0))
    m = make_maze(4, chamfer=1.0, rotate_deg=0.0)
    ang = np.degrees(np.arctan2(m.segments[:, 3] - m.segments[:, 1], m.segments[:, 2] - m.segments[:, 0])) % 90
    assert np.any(np.isclose(ang, 45.0))
    reachable_mask(get_world("maze7"), 0.1, 0.3)                         # start pose is in free space


@pytest.mark.parametrize("name", ["indoor1", "indoor5"])
def test_indoor_floor_is_connected_with_low_tables_and_tall_cabinets(name):
    w = get_world(name)
    cam = 1.2
    short = (w.height >= TABLE_HEIGHT_RANGE[0]) & (w.height <= TABLE_HEIGHT_RANGE[1])
    tall = (w.height >= CABINET_HEIGHT_RANGE[0]) & (w.height <= CABINET_HEIGHT_RANGE[1])
    assert short.sum() >= 5 and np.all(w.height[short] < cam) and tall.sum() >= 3 and np.all(w.height[tall] > cam)
    assert w.ceiling_height > cam
    cell = 0.1
    fm = free_mask(w, cell, 0.3)
    reach = reachable_mask(w, cell, 0.3)
    xy = world_grid_cell_centres(fm.mask.shape, fm.origin, cell)
    xmin, ymin, xmax, ymax = w.bounds()
    inside = (xy[..., 0] > xmin) & (xy[..., 0] < xmax) & (xy[..., 1] > ymin) & (xy[..., 1] < ymax) & fm.mask
    assert reach.mask.sum() >= 0.97 * inside.sum()                       # every room reachable, bar pockets
    assert _holes(reach.mask) >= 1                                       # corridor ring / inner doors


def test_occupancy_grid_matches_analytic_areas():
    # axis-aligned box at arbitrary offsets: per-cell overlap is a product of 1-D overlaps
    w = World("one", [[0.13, 0.41, 2.07, 0.41]], thickness=0.52, height=1.0, texture=0, decal=-1, blocks_laser=True)
    cell = 0.2
    g = occupancy_grid(w, cell, margin=0.5, supersample=8)
    xy = world_grid_cell_centres(g.grid.shape, g.origin, cell)

    def overlap(c, lo, hi):
        return np.clip(np.minimum(c + cell / 2, hi) - np.maximum(c - cell / 2, lo), 0, None) / cell

    # box spans x in [0.13, 2.07] (zero-length extension is only for zero-length segments), y in 0.41 +- 0.26
    exact = overlap(xy[..., 0], 0.13, 2.07) * overlap(xy[..., 1], 0.15, 0.67)
    assert np.abs(g.grid / 255.0 - exact).max() <= 2 / 8 + 1e-6
    assert abs((g.grid / 255.0).sum() * cell ** 2 - 1.94 * 0.52) < 0.02
    # a rotated box keeps its area; the top-left corner is the origin
    r = World("rot", [[0.0, 0.0, 3.0, 2.0]], thickness=0.4, height=1.0, texture=0, decal=-1, blocks_laser=True)
    g = occupancy_grid(r, 0.05, margin=0.3)
    assert abs((g.grid / 255.0).sum() * 0.05 ** 2 - math.hypot(3, 2) * 0.4) < 0.01
    xmin, _, _, ymax = r.bounds(0.3)
    assert g.origin == (xmin, ymax)
    # filters: laser_only drops visual-only boxes, min_height drops low ones
    m = get_world("maze1_digits")
    assert occupancy_grid(m, 0.1, laser_only=True).grid.sum() < occupancy_grid(m, 0.1).grid.sum()
    assert occupancy_grid(get_world("indoor1"), 0.1, min_height=1.2).grid.sum() < \
        occupancy_grid(get_world("indoor1"), 0.1).grid.sum()


@pytest.mark.parametrize("name", ["maze7", "indoor2"])
def test_free_mask_is_conservative_and_tight(name):
    w = get_world(name)
    cell, clearance = 0.1, 0.3
    fm = free_mask(w, cell, clearance)
    xy = world_grid_cell_centres(fm.mask.shape, fm.origin, cell).reshape(-1, 2)
    rng = np.random.default_rng(0)
    pick = rng.choice(len(xy), size=6000, replace=False)
    dist = _box_distance(w, xy[pick])
    free = fm.mask.reshape(-1)[pick]
    assert np.all(dist[free] >= clearance - 1e-9)                        # never claims free too close
    assert np.all(free[dist >= clearance + cell])                       # within one cell of exact


def test_bad_grid_arguments_raise():
    w = make_maze(1, 3, 3)
    with pytest.raises(ValueError, match="cell"):
        occupancy_grid(w, 0.0)
    with pytest.raises(ValueError, match="clearance"):
        free_mask(w, 0.1, -1.0)
    with pytest.raises(ValueError, match="corridor_width"):
        make_maze(1, corridor_width=0)
    with pytest.raises(ValueError, match="braid"):
        make_maze(1, braid=2.0)


def test_textures_are_deterministic_tileable_and_distinct():
    kinds = texture_kinds()
    imgs = [make_texture(k) for k in kinds]
    assert all(i.shape == (64, 64, 3) and i.dtype == np.uint8 for i in imgs)
    assert np.array_equal(make_texture("brick#3"), make_texture("brick#3"))
    assert not np.array_equal(make_texture("noise#1"), make_texture("noise#2"))
    assert len({i.tobytes() for i in imgs}) == len(kinds)
    for k, i in zip(kinds, imgs):     # seamless: the wrap-around seam looks like some seam inside the tile
        img = i.astype(float)
        for axis in (0, 1):
            inner = np.abs(np.diff(img, axis=axis)).mean(axis=(1 - axis, 2))    # per column/row boundary
            wrap = np.abs(np.take(img, 0, axis) - np.take(img, -1, axis)).mean()
            assert wrap <= 1.1 * inner.max() + 1.0, (k, axis)
    with pytest.raises(ValueError, match="unknown texture 'velvet'"):
        make_texture("velvet")
    d = decal_texture(7)
    assert d.shape == (64, 64, 3) and not np.array_equal(d, decal_texture(8))
    m = mip_stack(make_texture("brick"), 7)
    assert np.allclose(m[6].reshape(-1, 3).mean(0), make_texture("brick").reshape(-1, 3).mean(0), atol=0.6)
