"""Laser ground truth against world geometry, matplotlib's point-in-polygon and geometry.py's warp."""
from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from esm_lit import geometry as geo
from esm_lit.sim import gt
from esm_lit.sim.laser import Laser, LaserSpec
from sim_worlds import cluttered_room, point_in_boxes, segments_cross, square_room

SIZE, EXTENT, SS = 32, 7.68, 8


def _free_poses(world, n, seed, lo=-3.5, hi=3.5):
    rng = np.random.default_rng(seed)
    p = np.column_stack([rng.uniform(lo, hi, (4 * n, 2)), rng.uniform(-np.pi, np.pi, 4 * n)])
    p = p[~point_in_boxes(world, p[:, :2], shrink=-0.4, laser_only=False)]     # 0.4 m from every box
    return p[:n]


def _subcells(poses, r, hits, angles, target, size=SIZE, ss=SS):
    """The sub-cell indicator: the same map at ss-times finer cells with supersample 1."""
    return gt.free_fraction_map(poses, angles, r, target, size * ss, EXTENT, 1, hits=hits)


def test_square_room_scan_gives_analytic_area():
    """Walls on sub-cell boundaries (sub-cell 0.03 m): the free area is exact up to the chords between rays; a
    rotated map adds boundary sampling error of at most half a sub-cell along the perimeter."""
    side, th = 4.04, 0.2                                   # inner faces at +-1.92 m = 64 sub-cells
    cell, sub = EXTENT / SIZE, EXTENT / SIZE / SS
    laser = Laser(square_room(side, th), LaserSpec(full_circle=True, n_rays=720, max_range=10.0))
    for heading, tol in ((0.0, 2e-3 * (side - th) ** 2), (0.5, 0.5 * sub * 4 * (side - th))):
        pose = np.array([[0.3, -0.33, heading]])
        r, hits = laser.scan(pose)
        m = gt.free_fraction_map(pose, laser.angles, r, pose[0], SIZE, EXTENT, SS, hits=hits)
        assert m.sum() * cell ** 2 == pytest.approx((side - th) ** 2, abs=tol)
    # an 80-degree laser looking along +x from the centre sees the triangle to the east wall
    laser80 = Laser(square_room(side, th), LaserSpec(fov_deg=80.0, n_rays=161, max_range=10.0))
    c = np.zeros((1, 3))
    r, hits = laser80.scan(c)
    m = gt.free_fraction_map(c, laser80.angles, r, c[0], SIZE, EXTENT, SS, hits=hits)
    d = side / 2 - th / 2
    assert m.sum() * cell ** 2 == pytest.approx(d * d * np.tan(np.radians(40.0)), rel=3e-3)


def test_block_mean_of_subcells_is_the_map():
    world = cluttered_room(seed=2)
    laser = Laser(world, LaserSpec(n_rays=91))
    poses = _free_poses(world, 5, seed=1)
    r, hits = laser.scan(poses)
    m = gt.free_fraction_map(poses, laser.angles, r, poses[-1], SIZE, EXTENT, SS, hits=hits)
    fine = _subcells(poses, r, hits, laser.angles, poses[-1])
    assert set(np.unique(fine)) <= {0.0, 1.0}
    np.testing.assert_allclose(m, geo.block_mean(fine, SS), atol=1e-6)


def test_rasteriser_matches_point_in_polygon():
    world = cluttered_room(seed=4)
    laser = Laser(world, LaserSpec(n_rays=61, fov_deg=100))
    poses = _free_poses(world, 6, seed=5)
    r, hits = laser.scan(poses)
    verts, nverts = gt.scan_polygons(poses, laser.angles, r, hits)
    target = poses[0]
    fine = _subcells(poses, r, hits, laser.angles, target).astype(bool)
    centres = geo.agent_to_world(target, geo.cell_centres_agent(SIZE * SS, EXTENT / (SIZE * SS)))
    inside = np.zeros(fine.shape, bool)
    for k in range(len(poses)):
        inside |= MplPath(verts[k, :nverts[k]]).contains_points(centres.reshape(-1, 2)).reshape(fine.shape)
    assert (fine != inside).mean() < 1e-3          # disagreements only on polygon boundaries (ties)
    assert fine.sum() > 1000


def test_no_free_space_inside_or_behind_walls():
    world = cluttered_room(seed=0)
    spec = LaserSpec(n_rays=181)
    laser = Laser(world, spec)
    poses = _free_poses(world, 8, seed=2)
    r, hits = laser.scan(poses)
    target = poses[-1]
    fine = _subcells(poses, r, hits, laser.angles, target)
    sub = EXTENT / (SIZE * SS)
    centres = geo.agent_to_world(target, geo.cell_centres_agent(SIZE * SS, sub))
    free_pts = centres[fine > 0]
    # no free sub-cell centre inside a laser-visible box footprint (beyond a one-sub-cell boundary band)
    assert not point_in_boxes(world, free_pts, shrink=sub, min_height=spec.height).any()
    # every free cell has a sub-cell visible (no wall crossing) from some scan origin
    m = geo.block_mean(fine, SS)
    edges = laser.edges
    cells = centres.reshape(SIZE, SS, SIZE, SS, 2)
    for (i, j) in zip(*np.nonzero(m > 0)):
        pts = cells[i, :, j, :].reshape(-1, 2)[fine.reshape(SIZE, SS, SIZE, SS)[i, :, j, :].reshape(-1) > 0]
        seen = np.zeros(len(pts), bool)
        for p in poses:
            seen |= ~segments_cross(np.broadcast_to(p[:2], pts.shape), pts, edges)
            if seen.any():
                break
        assert seen.any(), f"cell {(i, j)} is free but no sub-cell is visible from any scan origin"


def test_agent_cell_is_free():
    """The agent stands on the corner of the four central cells: a 90-degree laser sees half of each forward one
    (|l| < f), a full-circle laser all four."""
    world = cluttered_room(seed=0)
    c = SIZE // 2
    for p in _free_poses(world, 5, seed=7):
        for full in (False, True):
            laser = Laser(world, LaserSpec(full_circle=full, n_rays=180))
            r, hits = laser.scan(p[None])
            m = gt.free_fraction_map(p[None], laser.angles, r, p, SIZE, EXTENT, SS, hits=hits)
            if full:
                assert (m[c - 1:c + 1, c - 1:c + 1] > 0.9).all()
            else:
                np.testing.assert_allclose(m[c - 1, c - 1:c + 1], 0.5, atol=0.07)
                assert (m[c:, :] == 0).all()                               # nothing behind a forward laser


def test_occupancy_fraction_of_a_box():
    corners = np.array([[[0.1, 0.1], [0.5, 0.1], [0.5, 0.3], [0.1, 0.3]]])
    origin, shape = gt.global_grid((0.0, 0.0, 1.0, 1.0), 0.1)
    occ = gt.occupancy_fraction(corners, origin, shape, 0.1, supersample=4)
    assert occ.sum() * 0.01 == pytest.approx(0.4 * 0.2)
    uv = geo.world_to_grid(np.array([0.3, 0.2]), origin, 0.1).astype(int)
    assert occ[uv[0], uv[1]] == 1.0 and occ[0, 0] == 0.0


def test_free_fraction_map_bad_input_names_key():
    with pytest.raises(ValueError, match="maps.size"):
        gt.free_fraction_map(np.zeros((1, 3)), np.linspace(-1, 1, 5), np.ones((1, 5)), np.zeros(3), 0, 7.68)
    with pytest.raises(ValueError, match="maps.extent_m"):
        gt.free_fraction_map(np.zeros((1, 3)), np.linspace(-1, 1, 5), np.ones((1, 5)), np.zeros(3), 8, -1.0)


def test_accumulated_map_contains_warped_previous_map():
    """geometry.warp_map moves the accumulated map of t-1 into frame t, where it must lie inside the accumulated map
    of t (computed over [t-k, t] so the step that left the window still counts): >= 95 % of its free mass."""
    from esm_lit.sim.trajectory import Planner, TrajectorySpec
    from sim_worlds import ring_corridor
    import torch

    world, k, T = ring_corridor(), 16, 140
    poses, delta = Planner(world, TrajectorySpec()).plan(T, np.random.default_rng(0))
    laser = Laser(world, LaserSpec())
    r, hits = laser.scan(poses)
    polys = gt.scan_polygons(poses, laser.angles, r, hits)
    steps = np.arange(T)
    acc = gt.egocentric_maps(polys, poses, gt.sliding_windows(T, k), steps, SIZE, EXTENT, SS)
    ext = gt.egocentric_maps(polys, poses, gt.sliding_windows(T, k + 1), steps, SIZE, EXTENT, SS)
    warped = geo.warp_map(torch.from_numpy(acc[:-1]), delta[1:], EXTENT).numpy()
    inside = np.minimum(warped, ext[1:]).sum(axis=(1, 2)) / np.maximum(warped.sum(axis=(1, 2)), 1e-9)
    assert inside.min() >= 0.95, inside.min()
    # and the maps are really moving: without the warp containment is clearly worse on turning steps
    raw = np.minimum(acc[:-1], ext[1:]).sum(axis=(1, 2)) / np.maximum(acc[:-1].sum(axis=(1, 2)), 1e-9)
    assert raw.mean() < inside.mean()
    # the current map (window 1) is inside the accumulated map, which only grows over a window's first k steps
    cur = gt.egocentric_maps(polys, poses, gt.sliding_windows(T, 1), steps, SIZE, EXTENT, SS)
    assert (cur <= acc + 1e-6).all()


def _star(rng, n, centre, r_lo, r_hi):
    """A random star-shaped (generally non-convex) polygon: (n, 2)."""
    a = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(r_lo, r_hi, n)
    return centre + np.column_stack([r * np.cos(a), r * np.sin(a)])


@pytest.mark.parametrize("size, extent, ss", [(32, 7.68, 8), (9, 3.0, 8), (20, 5.0, 3), (100, 7.68, 1)])
def test_union_fraction_matches_point_in_polygon(size, extent, ss):
    """Random star polygons (some beyond the map, one covering it, one outside it) against matplotlib's
    point-in-polygon at every sub-cell centre: word-multiple and ragged rows, the byte-count and generic paths."""
    rng = np.random.default_rng(size * 10 + ss)
    n_v, P, T = 23, 12, 9
    verts = np.stack([_star(rng, n_v, rng.uniform(-3, 3, 2), 0.2, rng.uniform(0.5, 4.0)) for _ in range(P)])
    verts[0] = _star(rng, n_v, np.zeros(2), 30.0, 40.0)                  # covers every map
    verts[1] = _star(rng, n_v, np.array([60.0, 0.0]), 1.0, 2.0)           # outside every map
    nverts = rng.integers(3, n_v + 1, P)
    nverts[:2] = n_v
    poses = np.column_stack([rng.uniform(-1, 1, (T, 2)), rng.uniform(-np.pi, np.pi, T)])
    lo = rng.integers(1, P - 3, T)
    windows = np.stack([lo, lo + rng.integers(1, 4, T)], axis=1)
    windows[0] = (0, 1)
    windows[1] = (1, 2)
    A = geo.world_to_map_affine(poses, size, extent / size, ss)
    got = gt.union_fraction(verts, windows, A, (size, size), ss, nverts)
    sub = extent / size / ss
    for t in range(T):
        centres = geo.agent_to_world(poses[t], geo.cell_centres_agent(size * ss, sub)).reshape(-1, 2)
        inside = np.zeros(len(centres), bool)
        for p in range(*windows[t]):
            inside |= MplPath(verts[p, :nverts[p]]).contains_points(centres)
        oracle = geo.block_mean(inside.reshape(size * ss, size * ss).astype(np.float64), ss)
        np.testing.assert_allclose(got[t], oracle, atol=1e-6, err_msg=f"target {t}")
    assert (got[0] == 1).all() and (got[1] == 0).all()
    # the serial kernel (one target per call) and the threaded one (all targets) agree bit for bit
    one = np.concatenate([gt.union_fraction(verts, windows[t:t + 1], A[t:t + 1], (size, size), ss, nverts)
                          for t in range(T)])
    many = gt.union_fraction(verts, np.tile(windows, (8, 1)), np.tile(A, (8, 1, 1)), (size, size), ss, nverts)
    np.testing.assert_array_equal(one, got)
    np.testing.assert_array_equal(many, np.tile(got, (8, 1, 1)))
