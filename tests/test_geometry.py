"""Property tests of the one coordinate convention (esm_lit.geometry) against analytic geometry."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from esm_lit import geometry as G

rng = np.random.default_rng(0)


def random_poses(n):
    return np.stack([rng.uniform(-20, 20, n), rng.uniform(-20, 20, n), rng.uniform(-np.pi, np.pi, n)], axis=1)


def test_compose_invert_identity():
    p = random_poses(200)
    ident = G.compose(p, G.invert(p))
    np.testing.assert_allclose(ident, 0, atol=1e-9)
    np.testing.assert_allclose(G.compose(G.invert(p), p), 0, atol=1e-9)


def test_compose_associative():
    a, b, c = random_poses(50), random_poses(50), random_poses(50)
    np.testing.assert_allclose(G.compose(G.compose(a, b), c), G.compose(a, G.compose(b, c)), atol=1e-9)


def test_integrate_reproduces_poses_and_deltas_roundtrip():
    T = 300
    A = np.stack([rng.uniform(-G.MAX_TURN_RAD, G.MAX_TURN_RAD, T), rng.uniform(0, 0.1, T),
                  rng.uniform(-np.pi, np.pi, T)], axis=1)
    deltas = G.egomotion_to_delta(A)
    deltas[0] = 0
    poses = G.integrate(deltas, start=(1.0, 2.0, 0.3))
    np.testing.assert_allclose(G.deltas_from_poses(poses)[1:], deltas[1:], atol=1e-9)
    # explicit world-frame recursion as an independent oracle
    x, y, th = 1.0, 2.0, 0.3
    for t in range(T):
        dx, dy, dth = deltas[t]
        x, y = x + math.cos(th) * dx - math.sin(th) * dy, y + math.sin(th) * dx + math.cos(th) * dy
        th = th + dth
        assert abs(poses[t, 0] - x) < 1e-8 and abs(poses[t, 1] - y) < 1e-8
        assert abs(G.wrap_angle(poses[t, 2] - th)) < 1e-8


def test_egomotion_delta_roundtrip_and_meaning():
    A = np.array([[0.1, 0.1, 0.0], [-0.05, 0.07, np.pi / 2], [0.0, 0.0, 0.0]])
    d = G.egomotion_to_delta(A)
    np.testing.assert_allclose(d[0], [0.1, 0, 0.1], atol=1e-12)      # forward
    np.testing.assert_allclose(d[1], [0, 0.07, -0.05], atol=1e-12)   # leftward
    back = G.delta_to_egomotion(d)
    np.testing.assert_allclose(back, A, atol=1e-12)


def test_egomotion_limits():
    G.check_egomotion_limits([[0.1, 0, G.MAX_TURN_RAD]])
    with pytest.raises(ValueError, match="step 1"):
        G.check_egomotion_limits([[0, 0, 0], [0.2, 0, 0]])
    with pytest.raises(ValueError, match="turn"):
        G.check_egomotion_limits([[0, 0, math.radians(11)]])


def test_agent_world_points_roundtrip_and_forward_left():
    pose = np.array([3.0, -1.0, np.pi / 2])  # facing north
    w = G.agent_to_world(pose, np.array([[1.0, 0.0], [0.0, 1.0]]))
    np.testing.assert_allclose(w, [[3.0, 0.0], [2.0, -1.0]], atol=1e-12)  # forward = north, left = west
    pts = rng.normal(size=(100, 2))
    np.testing.assert_allclose(G.world_to_agent(pose, G.agent_to_world(pose, pts)), pts, atol=1e-12)


def test_map_indexing_forward_up_left_left():
    n, cell = 32, 0.24
    uv = G.agent_to_map(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), n, cell)
    np.testing.assert_allclose(uv[0], [16, 16])
    assert uv[1, 0] < 16 and uv[1, 1] == 16   # forward = up
    assert uv[2, 1] < 16 and uv[2, 0] == 16   # left = image-left
    pts = rng.uniform(-3, 3, size=(50, 2))
    np.testing.assert_allclose(G.map_to_agent(G.agent_to_map(pts, n, cell), n, cell), pts, atol=1e-12)


def test_world_grid_roundtrip():
    pts = rng.uniform(-10, 10, size=(50, 2))
    uv = G.world_to_grid(pts, (-12.0, 12.0), 0.1)
    assert (uv > 0).all()
    np.testing.assert_allclose(G.grid_to_world(uv, (-12.0, 12.0), 0.1), pts, atol=1e-9)



@pytest.mark.parametrize("size, cell, ss", [(32, 0.24, 8), (17, 0.5, 1), (8, 1.92, 3)])
def test_world_to_map_affine_matches_agent_to_map(size, cell, ss):
    """(col, row) from the affine matrix = s * (v, u) of agent_to_map(world_to_agent(pose, p)), random poses."""
    poses = random_poses(40)
    A = G.world_to_map_affine(poses, size, cell, ss)
    assert A.shape == (40, 2, 3)
    for pose, a in zip(poses, A):
        pts = pose[:2] + rng.uniform(-6, 6, size=(30, 2))
        oracle = G.agent_to_map(G.world_to_agent(pose, pts), size, cell)[..., ::-1] * ss
        np.testing.assert_allclose(pts @ a[:, :2].T + a[:, 2], oracle, atol=1e-9)
    # the agent sits at the sub-cell grid's centre and its forward point is straight up
    a = G.world_to_map_affine(poses[:1], size, cell, ss)[0]
    fwd = G.agent_to_world(poses[0], [cell, 0.0])
    np.testing.assert_allclose(a @ [*poses[0, :2], 1.0], [size * ss / 2] * 2, atol=1e-9)
    np.testing.assert_allclose(a @ [*fwd, 1.0], [size * ss / 2, size * ss / 2 - ss], atol=1e-9)


@pytest.mark.parametrize("ss", [1, 4])
def test_world_to_grid_affine_matches_world_to_grid(ss):
    for _ in range(10):
        origin, cell = rng.uniform(-20, 20, 2), rng.uniform(0.05, 1.0)
        pts = rng.uniform(-30, 30, size=(50, 2))
        a = G.world_to_grid_affine(origin, cell, ss)
        assert a.shape == (1, 2, 3)
        oracle = G.world_to_grid(pts, origin, cell)[..., ::-1] * ss
        np.testing.assert_allclose(pts @ a[0, :, :2].T + a[0, :, 2], oracle, atol=1e-9)

def _blob_map(n, cell, centre_agent, radius):
    """A disk of radius (m) around an agent-frame point, rasterised at cell centres."""
    fl = G.cell_centres_agent(n, cell)
    return (np.linalg.norm(fl - np.asarray(centre_agent), axis=-1) < radius).astype(np.float32)


@pytest.mark.parametrize("delta", [[0.5, 0.0, 0.0], [0.0, -0.6, 0.0], [0.3, 0.2, 0.15], [0.0, 0.0, -0.17]])
def test_warp_matches_analytic_motion(delta):
    """A disk at agent point q in frame t-1 must appear at the analytic point in frame t."""
    n, cell = 64, 0.125
    q = np.array([1.5, 0.8])
    m_prev = _blob_map(n, cell, q, 0.6)
    out = G.warp_map(torch.from_numpy(m_prev)[None], np.asarray([delta]), n * cell)[0].numpy()
    q_world = G.agent_to_world([0, 0, 0], q)
    q_t = G.world_to_agent(delta, q_world)  # pose t = delta in frame t-1
    expected = _blob_map(n, cell, q_t, 0.6)
    inter = (out > 0.5) & (expected > 0.5)
    iou = inter.sum() / ((out > 0.5) | (expected > 0.5)).sum()
    assert iou > 0.9


def test_warp_identity_and_integer_shift():
    n, cell = 32, 0.25
    m = torch.rand(2, 1, n, n)
    out = G.warp_map(m, np.zeros((2, 3)), n * cell)
    torch.testing.assert_close(out, m, atol=1e-5, rtol=0)
    # forward by 3 cells: content moves down by 3 rows
    out = G.warp_map(m, np.array([[3 * cell, 0, 0]] * 2), n * cell)
    torch.testing.assert_close(out[:, :, 3:, :], m[:, :, :-3, :], atol=1e-5, rtol=0)
    assert out[:, :, :3].abs().max() == 0
    # left by 2 cells: content moves right by 2 columns
    out = G.warp_map(m, np.array([[0, 2 * cell, 0]] * 2), n * cell)
    torch.testing.assert_close(out[..., 2:], m[..., :-2], atol=1e-5, rtol=0)


def test_warp_roundtrip():
    n, cell = 64, 0.1
    m = torch.from_numpy(_blob_map(n, cell, [0.5, -0.3], 1.2))[None]
    d = np.array([0.1, 0.05, 0.12])
    back = G.warp_map(G.warp_map(m, d[None], n * cell), G.invert(d)[None], n * cell)
    assert (back - m).abs().mean() < 0.02


def test_warp_matrix_inverse_and_gradient():
    d = np.array([[0.1, -0.04, 0.05]])
    th = G.warp_matrix(d, 7.68)
    np.testing.assert_allclose(G.delta_from_warp_matrix(th.double().numpy(), 7.68), d, atol=1e-6)
    dt = torch.tensor(d, requires_grad=True)
    G.warp_matrix(dt, 7.68).sum().backward()
    assert dt.grad is not None and torch.isfinite(dt.grad).all()


def test_stnbhwd_conversion_matches_authors_forward():
    """The authors' FORWARD matrix [[1,0,-c],[0,1,0]] (stnbhwd) moves a map down by 0.1 m at 15.36 m extent."""
    c = 0.1 * 32 / (0.06 * 2 * 128 * 16)
    th = G.stnbhwd_to_torch(np.array([[1, 0, -c], [0, 1, 0]]), 32)
    ours = G.warp_matrix(np.array([[0.1, 0, 0]]), 15.36).numpy()[0]
    # align_corners differ only by the k factor: the translation agrees within (1 - (N-1)/N)
    np.testing.assert_allclose(th[:, :2], ours[:, :2], atol=1e-7)
    np.testing.assert_allclose(th[:, 2], ours[:, 2], rtol=0.05, atol=1e-7)


def test_presets():
    assert G.local_map_preset("paper") == (32, 7.68)
    with pytest.raises(ValueError, match="unknown local map preset"):
        G.local_map_preset("nope")


def test_window_to_grid_matrix_samples_the_window_cell_centres():
    """The window's cell centres land where agent_to_world + world_to_grid put them; the inverse undoes it."""
    for _ in range(20):
        pose = random_poses(1)[0] * np.array([0.2, 0.2, 1.0])
        origin, cell, H, W, n = (-9.0, 7.0), 0.3, 50, 60, 8
        theta = G.window_to_grid_matrix(pose, origin, cell, (H, W), (n, n))
        grid = torch.nn.functional.affine_grid(theta, [1, 1, n, n], align_corners=False)[0].numpy()
        uv = np.stack([(grid[..., 1] + 1) * H / 2, (grid[..., 0] + 1) * W / 2], -1)
        oracle = G.world_to_grid(G.agent_to_world(pose, G.cell_centres_agent(n, cell)), origin, cell)
        np.testing.assert_allclose(uv, oracle, atol=1e-9)
        inv = G.grid_to_window_matrix(pose, origin, cell, (H, W), (n, n))
        back = torch.nn.functional.affine_grid(inv, [1, 1, H, W], align_corners=False)[0].numpy()
        w_uv = G.agent_to_map(G.world_to_agent(pose, G.world_grid_cell_centres((H, W), origin, cell)), n, cell)
        np.testing.assert_allclose(np.stack([(back[..., 1] + 1) * n / 2, (back[..., 0] + 1) * n / 2], -1), w_uv,
                                   atol=1e-9)


def test_window_to_grid_matrix_identity_at_heading_north():
    """Heading north (+y) at the centre of a world map of the window's size: the window is the map itself."""
    theta = G.window_to_grid_matrix((0.0, 0.0, np.pi / 2), (-2.0, 2.0), 0.25, (16, 16), (16, 16))
    np.testing.assert_allclose(theta[0].numpy(), [[1, 0, 0], [0, 1, 0]], atol=1e-12)
