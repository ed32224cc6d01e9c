"""The world-frame memory's inference shortcuts compute what the plain form computes: the cached base grid is
``F.affine_grid``, ``grid_to_window_matrix`` (a closed-form inverse) is ``torch.linalg.inv``, and in-place region updates of
``WorldMemory`` equal the copy-out / copy-back form (a reference with the original read and write)."""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from esm_lit import geometry as G
from esm_lit.models.grid_memory import WorldMemory, _affine_grid


def test_cached_affine_grid_is_affine_grid_bit_for_bit():
    g = torch.Generator().manual_seed(0)
    for h, w in [(32, 32), (41, 44), (7, 3), (500, 500)]:
        for _ in range(3):
            theta = torch.randn(1, 2, 3, generator=g)
            assert torch.equal(_affine_grid(theta, h, w), F.affine_grid(theta, [1, 1, h, w], align_corners=False))


def test_closed_form_inverse_is_grid_to_window_matrix():
    rng = np.random.default_rng(0)
    for _ in range(50):
        pose = np.array([*rng.uniform(-20, 20, 2), rng.uniform(-4, 4)])
        args = (pose, rng.uniform(-30, 30, 2), 0.24, (int(rng.integers(20, 60)),) * 2, (32, 32))
        fwd = G.window_to_grid_matrix(*args)
        ref = torch.linalg.inv(torch.cat([fwd, fwd.new_tensor([[[0.0, 0.0, 1.0]]])], 1))[:, :2]
        got = G.grid_to_window_matrix(*args)
        torch.testing.assert_close(got, ref, atol=1e-12, rtol=1e-12)


class _Reference(WorldMemory):
    """WorldMemory with the plain read / write: regions copied out and back, affine_grid."""

    def _footprint(self, b, h, w, margin):
        fl = np.array([[h / 2, w / 2], [h / 2, -w / 2], [-h / 2, w / 2], [-h / 2, -w / 2]]) * self.cell
        uv = G.world_to_grid(G.agent_to_world(self.pose[b], fl), self.origin, self.cell)
        return (math.floor(uv[:, 0].min()) - margin, math.ceil(uv[:, 0].max()) + margin,
                math.floor(uv[:, 1].min()) - margin, math.ceil(uv[:, 1].max()) + margin)

    def _region_origin(self, r0, c0):
        return G.grid_to_world(np.array([r0, c0], dtype=np.float64), self.origin, self.cell)

    def _read_window(self, h, w, c0, c1):
        out = []
        for b in range(self.batch):
            r0, r1, q0, q1 = self._footprint(b, h, w, margin=1)
            region = self._get_region(b, r0, r1, q0, q1, c0, c1)
            theta = G.window_to_grid_matrix(self.pose[b], self._region_origin(r0, q0), self.cell,
                                            (r1 - r0, q1 - q0), (h, w)).float()
            grid = F.affine_grid(theta, [1, c1 - c0, h, w], align_corners=False)
            out.append(F.grid_sample(region, grid, mode="bilinear", padding_mode="zeros", align_corners=False))
        return torch.cat(out, 0)

    def _write_window(self, values, c0, read=None):
        h, w = values.shape[-2:]
        change = None if read is None else values - read
        for b in range(self.batch):
            r0, r1, q0, q1 = self._footprint(b, h, w, margin=0)
            theta = G.grid_to_window_matrix(self.pose[b], self._region_origin(r0, q0), self.cell,
                                            (r1 - r0, q1 - q0), (h, w)).float()
            grid = F.affine_grid(theta, [1, 1, r1 - r0, q1 - q0], align_corners=False)
            mask = F.grid_sample(values.new_ones(1, 1, h, w), grid, mode="nearest", padding_mode="zeros",
                                 align_corners=False)
            src = values[b:b + 1] if change is None else change[b:b + 1]
            vals = F.grid_sample(src, grid, mode="bilinear", padding_mode="border", align_corners=False)
            old = self._get_region(b, r0, r1, q0, q1, c0, c0 + values.shape[1])
            self._set_region(b, r0, q0, c0, (1 - mask) * old + mask * (vals if change is None else old + vals))

    def _write_cell(self, values, c0):
        centre = G.map_to_agent(np.array([self.height // 2 + 0.5, self.width // 2 + 0.5]), self.height, self.cell)
        for b in range(self.batch):
            uv = G.world_to_grid(G.agent_to_world(self.pose[b], centre), self.origin, self.cell)
            self._set_region(b, int(math.floor(uv[0])), int(math.floor(uv[1])), c0, values[b:b + 1, :, None, None])


def test_world_memory_equals_the_plain_read_and_write():
    kw = dict(channels=5, height=40, width=40, cell=0.24, map_channels=2, start_pose=(0.3, -0.2, 1.1))
    fast, ref = WorldMemory(**kw), _Reference(**kw)
    rng = np.random.default_rng(4)
    g = torch.Generator().manual_seed(4)
    # turning in place, then walking out of the 9.6 m grid (windows partly and then wholly outside it)
    deltas = np.concatenate([np.stack([np.zeros(20), np.zeros(20), rng.uniform(-0.17, 0.17, 20)], 1),
                             np.stack([rng.uniform(0, 0.1, 60), rng.uniform(-0.05, 0.05, 60),
                                       rng.uniform(-0.17, 0.17, 60)], 1),
                             np.tile([[0.25, 0.0, 0.02]], (30, 1))])
    for t, d in enumerate(deltas):
        fresh = torch.rand(1, 2, 16, 16, generator=g)
        emb = torch.randn(1, 3, generator=g)
        for m in (fast, ref):
            m.move(d[None])
            prev = m.read_local(16, 16)
            m.write_local(0.5 * prev + fresh, read=prev if t % 3 else None)
            m.write_embedding(emb)
        torch.testing.assert_close(fast.read_local(16, 16), ref.read_local(16, 16), atol=1e-6, rtol=0)
    torch.testing.assert_close(fast.grid, ref.grid, atol=1e-6, rtol=0)
    torch.testing.assert_close(fast.read_embeddings(20, 20), ref.read_embeddings(20, 20), atol=1e-6, rtol=0)
    assert fast.grid[:, 2:].abs().sum() > 0 and fast.grid[:, 0].abs().sum() > 0


def test_single_pose_geometry_fast_paths_are_bit_identical():
    """compose / window_to_grid_matrix on one float64 pose take a Python-float path: same values as the array form
    (a list input takes the numpy path)."""
    rng = np.random.default_rng(1)
    for _ in range(500):
        a = np.array([*rng.uniform(-50, 50, 2), rng.uniform(-7, 7)])
        b = rng.uniform(-1, 1, 3)
        np.testing.assert_array_equal(G.compose(a, b), G.compose(list(a), list(b)))
        got = G.compose(a[None], b[None])
        assert got.shape == (1, 3)
        np.testing.assert_array_equal(got, G.compose(a[None].tolist(), b[None].tolist()))
        args = (rng.uniform(-30, 30, 2), 0.24, tuple(rng.integers(10, 600, 2)), tuple(rng.integers(2, 80, 2)))
        assert torch.equal(G.window_to_grid_matrix(a, *args), G.window_to_grid_matrix(list(a), *args))
