"""The egocentric renderer against pinhole geometry and a brute-force numpy ray caster."""
from __future__ import annotations

import math

import numpy as np
import pytest

from esm_lit.sim.occupancy import reachable_mask
from esm_lit.geometry import world_grid_cell_centres
from esm_lit.sim.presets import get_world
from esm_lit.sim.render import Renderer
from esm_lit.sim.world import Lighting, World

W = H = 64
F = 32.0           # focal length in pixels at 64 px and 90 degrees
CAM = 1.2


def _world(segs, thick, height, decal=-1, laser=True, **kw) -> World:
    n = len(segs)
    return World("test", np.asarray(segs, float), thick, height, np.zeros(n, np.int32), decal, laser,
                 textures=["plaster"], **kw)


def _span(z: float, h: float) -> tuple[int, int]:
    """Pinhole oracle: rows [ra, rb) covered by a floor-standing box face of height h at depth z."""
    ra = max(0, math.ceil(H / 2 - F * (h - CAM) / z - 0.5))
    rb = min(H, math.ceil(H / 2 + F * CAM / z - 0.5))
    return ra, rb


def test_wall_straight_ahead_depth_and_screen_height():
    D, h = 3.0, 2.0
    r = Renderer(_world([[D + 0.1, -50, D + 0.1, 50]], 0.2, h))
    rgb, depth = r.render(np.zeros((1, 3)))
    assert rgb.shape == (1, H, W, 3) and rgb.dtype == np.uint8
    assert depth.shape == (1, H, W) and depth.dtype == np.float32
    ra, rb = _span(D, h)
    for c in range(W):
        finite = np.nonzero(np.isfinite(depth[0, :, c]))[0]
        assert finite.min() == ra and finite.max() == rb - 1 and len(finite) == rb - ra
    # depth is along the optical axis: the same D in every column (the plan distance is D / cos(angle))
    assert np.allclose(depth[0][np.isfinite(depth[0])], D, atol=1e-5)
    assert np.all(np.isinf(depth[0, :ra])) and np.all(np.isinf(depth[0, rb:]))


def test_oblique_wall_depth_matches_projection():
    # a wall along the line x + y = 4 seen from the origin: depth per column from the ray-line intersection
    r = Renderer(_world([[4 + 10, -10 + 0.0, -10 + 0.0, 4 + 10]], 0.02, 3.0))
    _, depth = r.render(np.zeros(3))
    x_ndc = (np.arange(W) + 0.5) / W * 2 - 1
    left = -x_ndc                                        # (forward 1, left l) per unit depth
    z = 4.0 / (1.0 + left)                               # forward z, lateral z*l on x + y = 4 (front face ~ 0.01 m)
    inside = np.abs(z * left) < 9.0                      # rays that meet the finite wall
    assert inside.sum() > W // 3
    got = depth[0, H // 2]
    assert np.allclose(got[inside], (z - 0.01 * math.sqrt(2) / (1 + left))[inside], atol=2e-3)


def test_wall_to_the_left_shows_in_the_left_half():
    r = Renderer(_world([[-2, 1.5, 6, 1.5]], 0.2, 2.5))
    _, depth = r.render(np.zeros((1, 3)))
    cols = np.nonzero(np.isfinite(depth[0]).any(axis=0))[0]
    assert len(cols) > 10 and cols.max() < W // 2
    # turned right by 90 degrees the wall is behind-left: out of view
    _, depth = r.render(np.array([[0.0, 0.0, -math.pi / 2]]))
    assert np.isinf(depth).all()


@pytest.mark.parametrize("hfov", [60.0, 90.0, 120.0])
def test_rotation_moves_a_pillar_where_the_pinhole_says(hfov):
    pillar = [5.0 * math.cos(math.radians(25)), 5.0 * math.sin(math.radians(25))]
    r = Renderer(_world([pillar + pillar], 0.4, 2.5), hfov_deg=hfov)      # a 0.4 m square pillar
    th = np.radians(np.array([0.0, 10.0, 25.0, 40.0, hfov / 2 + 25 + 5]))
    poses = np.stack([np.zeros_like(th), np.zeros_like(th), th], axis=1)
    _, depth = r.render(poses)
    tan_half = math.tan(math.radians(hfov) / 2)
    for k, t in enumerate(th):
        bearing = math.radians(25) - t                       # + = to the left
        cols = np.nonzero(np.isfinite(depth[k]).any(axis=0))[0]
        if abs(bearing) > math.radians(hfov) / 2 + 0.02:
            assert len(cols) == 0                           # rotated past the field of view
            continue
        col = (1 - math.tan(bearing) / tan_half) / 2 * W    # continuous column of the pillar's centre
        assert len(cols) >= 2 and abs(cols.mean() + 0.5 - col) < 1.0


def test_box_lower_than_the_camera_occupies_only_the_lower_part():
    D, depth_box, h = 3.0, 0.8, 0.75
    table = _world([[D + depth_box / 2, -0.5, D + depth_box / 2, 0.5]], depth_box, h)
    r = Renderer(table)
    rgb, depth = r.render(np.zeros(3))
    c = W // 2
    finite = np.nonzero(np.isfinite(depth[0, :, c]))[0]
    ra_front, rb = _span(D, h)
    ra_back, _ = _span(D + depth_box, h)
    assert finite.min() == ra_back > H // 2 and finite.max() == rb - 1
    # front face at depth D, top face (seen between the back and front top edges) at the back edge's depth
    assert np.allclose(depth[0, ra_front:rb, c], D, atol=1e-5)
    assert np.allclose(depth[0, ra_back:ra_front, c], D + depth_box, atol=1e-5)
    # a tall wall behind the table shows above it in the same column
    both = _world([[D + depth_box / 2, -0.5, D + depth_box / 2, 0.5], [6.1, -20, 6.1, 20]], [depth_box, 0.2],
                  [h, 2.5])
    _, d2 = Renderer(both).render(np.zeros(3))
    ra_wall, rb_wall = _span(6.0, 2.5)
    assert np.allclose(d2[0, ra_wall:ra_back, c], 6.0, atol=1e-5)
    assert np.isinf(d2[0, :ra_wall, c]).all()
    assert np.allclose(d2[0, ra_back:rb, c], depth[0, ra_back:rb, c])


def _brute_force_centre_depth(world: World, poses: np.ndarray, hfov: float) -> np.ndarray:
    """Oracle: nearest hit along each column ray over all footprint edges (numpy, no grid), (B, W)."""
    seg, _ = world.edges()
    tan_half = math.tan(math.radians(hfov) / 2)
    left = -((np.arange(W) + 0.5) / W * 2 - 1) * tan_half
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    dx, dy = c - s * left, s + c * left                           # (B, W), forward component 1
    ex, ey = seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]
    wx = seg[None, None, :, 0] - poses[:, 0, None, None]
    wy = seg[None, None, :, 1] - poses[:, 1, None, None]
    den = dx[..., None] * ey - dy[..., None] * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wx * ey - wy * ex) / den
        u = (wx * dy[..., None] - wy * dx[..., None]) / den
    t = np.where((u >= 0) & (u <= 1) & (t > 1e-3), t, np.inf)
    return t.min(axis=-1)


@pytest.mark.parametrize("name", ["maze7", "indoor1"])
def test_depth_matches_a_brute_force_ray_caster(name):
    w = get_world(name)
    fm = reachable_mask(w, 0.1, 0.4)
    xy = world_grid_cell_centres(fm.mask.shape, fm.origin, fm.cell)[fm.mask]
    rng = np.random.default_rng(1)
    poses = np.concatenate([xy[rng.integers(len(xy), size=48)], rng.uniform(-np.pi, np.pi, (48, 1))], axis=1)
    r = Renderer(w)
    rgb, depth = r.render(poses)
    assert np.all(depth[np.isfinite(depth)] > 0)
    # the row just above the horizon sees the nearest box taller than the camera (all walls are)
    tall = World("tall", w.segments[w.height > CAM], w.thickness[w.height > CAM], w.height[w.height > CAM], 0, -1,
                 True)
    expect = _brute_force_centre_depth(tall, poses, 90.0)
    got = depth[:, H // 2 - 1, :]
    assert np.isfinite(expect).all()
    assert np.allclose(got, expect, rtol=1e-5, atol=1e-5)
    # a pixel on the floor (no box in front) has +inf depth and a box pixel's depth is in front of the wall
    low = np.where(np.isfinite(depth[:, H // 2:, :]), depth[:, H // 2:, :], 0.0)
    assert np.all(low <= expect[:, None, :] + 1e-4)


def test_digit_decal_is_labelled_when_seen():
    wall = [2.1, -5, 2.1, 5]
    panel = [2.0 - 0.015, 0.4, 2.0 - 0.015, -0.4]
    w = _world([wall, panel], [0.2, 0.03], [2.8, 2.0], decal=[-1, 7], laser=[True, False])
    r = Renderer(w)
    f = r.render_full(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi]]))
    assert list(f.decal) == [7, -1] and f.decal_pixels[0] > 50 and f.decal_pixels[1] == 0
    assert list(r.visible_decal(np.zeros((1, 3)), min_pixels=10_000)) == [-1]
    # the panel is drawn with the decal texture (darker digit strokes on a coloured panel) in front of the wall
    c = W // 2
    ra, rb = _span(2.0 - 0.03, 2.0)
    assert np.allclose(f.depth[0, ra:rb, c], 1.97, atol=1e-4)
    assert np.allclose(f.depth[0, _span(2.0, 2.8)[0]:ra, c], 2.0, atol=1e-4)
    panel_px = f.rgb[0, ra:rb, 26:38].reshape(-1, 3).astype(int)
    tone = panel_px.sum(1)
    assert tone.min() < 0.4 * np.median(tone)                  # digit strokes on the panel


def test_lighting_and_fog():
    sunlit = _world([[3.1, -20, 3.1, 20]], 0.2, 2.8, lighting=Lighting(sun_dir=(1.0, 0.0), sun_strength=0.5))
    shaded = _world([[3.1, -20, 3.1, 20]], 0.2, 2.8, lighting=Lighting(sun_dir=(-1.0, 0.0), sun_strength=0.5))
    a = Renderer(sunlit).render(np.zeros(3))[0][0, 30].astype(float).mean()
    b = Renderer(shaded).render(np.zeros(3))[0][0, 30].astype(float).mean()
    assert b > a * 1.5            # the face looking back at the camera (-x) is lit by a sun shining from -x
    fog_rgb = (0.2, 0.9, 0.2)
    foggy = _world([[30.1, -200, 30.1, 200]], 0.2, 30.0, lighting=Lighting(fog_density=0.5, fog_rgb=fog_rgb))
    rgb = Renderer(foggy).render(np.zeros(3))[0]
    assert np.allclose(rgb[0, 28].astype(float) / 255, fog_rgb, atol=0.01)


def test_settings_are_validated_and_output_is_deterministic():
    w = get_world("maze1")
    for kw, key in ((dict(hfov_deg=5.0), "hfov_deg"), (dict(hfov_deg=175.0), "hfov_deg"), (dict(width=4), "width"),
                    (dict(height=0), "height"), (dict(camera_height=0.0), "camera_height")):
        with pytest.raises(ValueError, match=key):
            Renderer(w, **kw)
    r = Renderer(w, width=48, height=32, hfov_deg=120.0)
    with pytest.raises(ValueError, match="poses"):
        r.render(np.zeros((2, 2)))
    p = np.array([w.start_pose, w.start_pose])
    rgb, depth = r.render(p)
    assert rgb.shape == (2, 32, 48, 3) and depth.shape == (2, 32, 48)
    assert np.array_equal(rgb[0], rgb[1]) and np.array_equal(r.render(p)[0], rgb)
    # walls are visibly distinct from the floor (a CNN can tell free space from walls)
    full = Renderer(w).render_full(np.array([w.start_pose]))
    wall_px = full.rgb[0][np.isfinite(full.depth[0])].astype(float).mean(0)
    floor_px = full.rgb[0, -8:][np.isinf(full.depth[0, -8:])].astype(float).mean(0)
    assert np.abs(wall_px - floor_px).sum() > 60


@pytest.mark.slow
def test_parallel_kernel_matches_serial():
    w = get_world("maze6_digits")
    fm = reachable_mask(w, 0.1, 0.4)
    xy = world_grid_cell_centres(fm.mask.shape, fm.origin, fm.cell)[fm.mask]
    rng = np.random.default_rng(2)
    poses = np.concatenate([xy[rng.integers(len(xy), size=33)], rng.uniform(-np.pi, np.pi, (33, 1))], axis=1)
    a = Renderer(w).render_full(poses)
    b = Renderer(w, parallel=True).render_full(poses)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
