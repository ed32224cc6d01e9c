"""The laser scanner against analytic geometry and a brute-force numpy ray caster."""
from __future__ import annotations

import math

import numpy as np
import pytest

from esm_lit.sim.laser import Laser, LaserSpec, cast_rays, laser_edges
from sim_worlds import cluttered_room, point_in_boxes, square_room


def brute_force_ranges(edges, poses, angles, max_range):
    """Every ray against every edge (numpy), the independent oracle."""
    out = np.full((len(poses), len(angles)), max_range)
    for k, (x, y, th) in enumerate(poses):
        a = th + angles
        d = np.stack([np.cos(a), np.sin(a)], 1)[:, None, :]          # (R, 1, 2)
        p, q = edges[None, :, :2] - [x, y], edges[None, :, 2:] - [x, y]
        e = q - p
        den = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (p[..., 0] * e[..., 1] - p[..., 1] * e[..., 0]) / den
            u = (p[..., 0] * d[..., 1] - p[..., 1] * d[..., 0]) / den
        ok = (den != 0) & (t > 0) & (u >= 0) & (u <= 1)
        out[k] = np.minimum(np.where(ok, t, np.inf).min(axis=1), max_range)
    return out


def test_square_room_analytic():
    side, th = 4.0, 0.2
    laser = Laser(square_room(side, th), LaserSpec(full_circle=True, n_rays=360, max_range=10.0))
    pose = np.array([[0.3, -0.4, 0.7]])
    r, hits = laser.scan(pose)
    a = laser.angles + 0.7
    half = side / 2 - th / 2
    # distance to the inner faces x = +-half, y = +-half from (0.3, -0.4)
    with np.errstate(divide="ignore"):
        tx = np.where(np.cos(a) > 0, (half - 0.3) / np.cos(a), (-half - 0.3) / np.cos(a))
        ty = np.where(np.sin(a) > 0, (half + 0.4) / np.sin(a), (-half + 0.4) / np.sin(a))
    expected = np.minimum(np.abs(tx), np.abs(ty))
    np.testing.assert_allclose(r[0], expected, rtol=1e-5)
    assert (hits >= 0).all()


@pytest.mark.parametrize("full_circle", [False, True])
def test_matches_brute_force(full_circle):
    world = cluttered_room(seed=3)
    spec = LaserSpec(fov_deg=120, n_rays=97, max_range=6.0, full_circle=full_circle)
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-3.5, 3.5, (60, 2)), rng.uniform(-np.pi, np.pi, 60)])
    poses = poses[~point_in_boxes(world, poses[:, :2], min_height=spec.height)]   # outside every box
    edges = laser_edges(world, spec.height)
    r, _ = cast_rays(edges, poses, spec)
    ref = brute_force_ranges(edges, poses, spec.angles, spec.max_range)
    assert len(poses) > 30
    np.testing.assert_allclose(r, ref, rtol=1e-5, atol=1e-5)


def test_height_band_and_visual_only_boxes():
    world = cluttered_room(seed=1)
    low = laser_edges(world, height=0.3)
    high = laser_edges(world, height=1.5)
    # visual-only decal cube is never an edge; low boxes (0.5 m, 1 m) drop out at 1.5 m
    n_visible = lambda h: int((world.blocks_laser & (world.height > h)).sum()) * 4
    assert low.shape[0] == n_visible(0.3) and high.shape[0] == n_visible(1.5) < low.shape[0]
    # a ray straight at the decal cube (at (2, 2), seen from (2, 0) looking north) passes through it
    spec = LaserSpec(fov_deg=1.0, n_rays=3, max_range=20.0)
    r, _ = cast_rays(low, np.array([[2.0, 0.0, math.pi / 2]]), spec)
    assert r[0, 1] > 2.5                                              # not stopped at the cube's face (y = 1.6)


def test_default_fov_is_camera_fov_and_angles():
    spec = LaserSpec()
    assert spec.fov_deg == 90.0
    a = spec.angles
    assert a[0] == pytest.approx(-math.pi / 4) and a[-1] == pytest.approx(math.pi / 4)
    full = LaserSpec(full_circle=True, n_rays=8).angles
    np.testing.assert_allclose(np.diff(full), 2 * math.pi / 8)


@pytest.mark.parametrize("kwargs, key", [({"fov_deg": 0.0}, "fov_deg"), ({"fov_deg": 400.0}, "fov_deg"),
                                         ({"n_rays": 1}, "n_rays"), ({"max_range": -1.0}, "max_range"),
                                         ({"height": -0.1}, "height")])
def test_bad_settings_name_the_key(kwargs, key):
    with pytest.raises(ValueError, match=f"laser.{key}"):
        LaserSpec(**kwargs)
