"""Grid Unit memories: eq. 4 / eq. 5 by hand, egocentric == world for whole-cell moves, world blurs less over
1,000 steps, expandable == world inside the first H x W and keeps going outside."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from esm_lit import geometry as G
from esm_lit.bench.models import memory_vs_truth
from esm_lit.models.grid_memory import EgocentricMemory, ExpandableMemory, WorldMemory


def test_eq4_eq5_on_a_hand_made_memory():
    mem = EgocentricMemory(channels=2, height=6, width=6, cell=1.0, map_channels=1)
    M = np.arange(36, dtype=np.float32).reshape(6, 6)
    mem.memory[0, 0] = torch.as_tensor(M)
    np.testing.assert_array_equal(mem.read_local(2, 2)[0, 0].numpy(), M[2:4, 2:4])  # eq. 4
    mem.move(np.array([[1.0, 0.0, 0.0]]))  # forward one cell: S shifts the map down one row, row 0 enters empty
    b = np.full((2, 2), -1.0, dtype=np.float32)
    mem.write_local(torch.as_tensor(b)[None])
    expect = np.vstack([np.zeros((1, 6)), M[:-1]])
    expect[2:4, 2:4] = b  # eq. 5: (1 - R) S(M) + R b
    np.testing.assert_allclose(mem.global_map()[0].numpy(), expect, atol=1e-5)
    mem.write_embedding(torch.tensor([[7.0]]))
    assert mem.memory[0, 1, 3, 3] == 7 and mem.read_visits(6, 6)[0].sum() == 1
    assert mem.read_embeddings(2, 2)[0, 0, 1, 1] == 7


def _whole_cell_walk(rng, steps, cell):
    moves = [(cell, 0, 0), (2 * cell, 0, 0), (0, cell, 0), (0, -cell, 0), (0, 0, np.pi / 2), (0, 0, -np.pi / 2)]
    return np.array([moves[i] for i in rng.integers(len(moves), size=steps)], dtype=np.float64)


def _run(mems, deltas, rng, n=8, emb=2):
    for d in deltas:
        local, e = torch.rand(1, 1, n, n, generator=rng), torch.rand(1, emb, generator=rng)
        for m in mems:
            m.move(d[None])
            m.write_local(local)
            m.write_embedding(e)


def test_egocentric_equals_world_for_whole_cell_moves():
    H, cell = 80, 0.25
    kw = dict(channels=3, height=H, width=H, cell=cell, map_channels=1)
    ego, world = EgocentricMemory(**kw), WorldMemory(**kw)
    deltas = _whole_cell_walk(np.random.default_rng(0), 40, cell)
    reach = np.abs(G.integrate(deltas)[:, :2]).max() + 4 * cell  # farthest written cell from the start, per axis
    assert 2 * reach < H * cell / 2  # nothing ever leaves either memory, so they must agree exactly
    _run([ego, world], deltas, torch.Generator().manual_seed(0))
    for c in range(4):
        torch.testing.assert_close(world.global_map(c), ego.global_map(c), atol=1e-4, rtol=0)  # float32 round-off
    torch.testing.assert_close(world.read_embeddings(16, 16), ego.read_embeddings(16, 16), atol=1e-4, rtol=0)
    assert 10 < ego.read_visits(H, H).sum() < 40  # the walk revisits cells: fewer than 40 distinct visits


def test_egocentric_and_world_agree_for_continuous_moves():
    kw = dict(channels=1, height=48, width=48, cell=0.25)
    ego, world = EgocentricMemory(**kw), WorldMemory(**kw)
    rng = np.random.default_rng(1)
    deltas = np.stack([rng.uniform(0, 0.1, 30), rng.uniform(-0.03, 0.03, 30), rng.uniform(-0.17, 0.17, 30)], 1)
    local = torch.zeros(1, 1, 16, 16)
    local[..., 4:12, 6:10] = 1.0  # a sharp blob
    for d in deltas:
        for m in (ego, world):
            m.move(d[None])
            m.write_local(local)
    diff = (world.global_map() - ego.global_map()).abs()
    assert diff.mean() < 0.02 and diff.max() < 0.6  # measured 0.004 / 0.44: bilinear vs nearest-mask edges


def test_world_memory_stays_closer_to_ground_truth_over_1000_steps():
    mse = memory_vs_truth(1000)  # analytic world_fn as the oracle
    assert mse["seen_cells"] > 300
    assert mse["world"] < 0.85 * mse["ego"]  # measured 0.0107 vs 0.0151 (bench: models.memory_1000steps_*)


def test_expandable_equals_world_inside_and_keeps_going_outside():
    kw = dict(channels=3, height=24, width=24, cell=0.5, map_channels=1)
    world, exp = WorldMemory(**kw), ExpandableMemory(**kw, tile=8)
    rng = np.random.default_rng(2)
    out = np.tile([[0.5, 0.0, 0.0]], (30, 1))  # 15 m straight ahead: leaves the 12 m world grid
    deltas = np.concatenate([_whole_cell_walk(rng, 10, 0.5),
                             np.stack([rng.uniform(0, 0.1, 10), rng.uniform(-0.05, 0.05, 10),
                                       rng.uniform(-0.17, 0.17, 10)], 1), out])
    _run([world, exp], deltas, torch.Generator().manual_seed(1), n=8)
    for c in range(4):
        torch.testing.assert_close(exp.world_map(c, rows=(0, 24), cols=(0, 24)), world.world_map(c))
    r0, r1, c0, c1 = exp.bounds()
    assert (r1 - r0) * (c1 - c0) > 24 * 24  # grew beyond the fixed grid
    assert exp.global_map(0).abs().sum() > 0 and world.global_map(0).abs().sum() == 0  # only exp still sees the
    assert exp.read_local(8, 8).abs().sum() > 0  # recent windows once the agent has left the world grid


def test_memory_argument_errors():
    with pytest.raises(ValueError, match="channels"):
        EgocentricMemory(channels=4, map_channels=2, emb_channels=3, height=8, width=8)
    with pytest.raises(ValueError, match="square"):
        WorldMemory(channels=2, height=8, width=10)
    mem = EgocentricMemory(channels=3, height=8, width=8)
    with pytest.raises(ValueError, match="parity"):
        mem.read_local(3, 3)
    with pytest.raises(ValueError, match="D=2"):
        mem.write_embedding(torch.zeros(1, 5))


@pytest.mark.parametrize("cls", [WorldMemory, ExpandableMemory])
def test_change_write_leaves_unchanged_cells_exact_where_a_replace_write_blurs(cls):
    kw = dict(channels=1, height=64, width=64, cell=0.25)
    rng = np.random.default_rng(3)
    deltas = np.stack([rng.uniform(0, 0.07, 60), rng.uniform(-0.03, 0.03, 60), rng.uniform(-0.1, 0.1, 60)], 1)
    change, replace = cls(**kw), cls(**kw)
    first = (torch.rand(1, 1, 16, 16, generator=torch.Generator().manual_seed(0)) > 0.5).float()
    for m in (change, replace):
        m.write_local(first)
    stored = change.world_map().clone()
    for d in deltas:  # a read-modify-write cycle per step that modifies nothing
        for m, use_read in ((change, True), (replace, False)):
            m.move(d[None])
            window = m.read_local(16, 16)
            m.write_local(window, read=window if use_read else None)
    torch.testing.assert_close(change.world_map(), stored, atol=1e-6, rtol=0)  # bit-for-bit up to float round-off
    blur = (replace.world_map() - stored).abs().sum()
    assert blur > 30.0  # resampling every step smears the stored map (measured 139 cells of L1 error)


def test_change_write_is_eq5_for_whole_cell_moves():
    kw = dict(channels=2, height=40, width=40, cell=0.5, map_channels=2)
    a, b = WorldMemory(**kw), WorldMemory(**kw)
    gen = torch.Generator().manual_seed(1)
    for d in _whole_cell_walk(np.random.default_rng(4), 25, 0.5):
        new = torch.rand(1, 2, 8, 8, generator=gen)
        for m, use_read in ((a, True), (b, False)):
            m.move(d[None])
            prev = m.read_local(8, 8)
            m.write_local(new, read=prev if use_read else None)
    torch.testing.assert_close(a.world_map(0), b.world_map(0), atol=1e-5, rtol=0)
    torch.testing.assert_close(a.world_map(1), b.world_map(1), atol=1e-5, rtol=0)
    with pytest.raises(ValueError, match="read must match"):
        a.write_local(torch.zeros(1, 2, 8, 8), read=torch.zeros(1, 1, 8, 8))
