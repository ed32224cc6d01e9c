"""Keyframe submaps (runtime/submaps.py) behind the pose graph's redraw: a correction moves only the submaps whose
keyframes moved and re-composes only their footprints. Oracles: the map the memory drew step by step, a numpy
confidence-weighted mean of the submaps, the analytic image of a submap under a rigid motion (a quarter turn about
a grid corner maps cell centres onto cell centres), scipy's bilinear map_coordinates for a general one."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.ndimage import map_coordinates

from esm_lit import geometry as G
from esm_lit.models import BVU
from esm_lit.models.merge import GatedMerge, TanhMerge
from esm_lit.models.pose_graph import PoseGraph
from esm_lit.models.view_registration import ViewRegistration
from esm_lit.runtime.core import ESMNCore
from esm_lit.runtime.corrections import PoseGraphCorrection, build_correction
from esm_lit.runtime.parts import build_memory
from esm_lit.settings import CorrectionSettings
sys.path.insert(0, str(Path(__file__).resolve().parent))
from stub_nets import FrameCode, FrameIsTheMap  # noqa: E402

EXTENT, N = 8.0, 32          # cell 0.25 m: whole-cell moves are exact in float32
CELL = EXTENT / N
EVERY = 4
FWD, LEFT = np.array([CELL, 0.0, 0.0]), np.array([0.0, 0.0, np.pi / 2])


def _frame(g: torch.Generator) -> torch.Tensor:
    """A random view: free logits in ch0, confidence logits in ch1 (softplus(20 x) in ~[1, 4]), a code in ch2."""
    return torch.stack([torch.rand(N, N, generator=g) * 2 - 1, 0.05 + 0.15 * torch.rand(N, N, generator=g),
                        torch.rand(N, N, generator=g)])[None]


def _run(route, dtype="float32", write_window=None, seed=0, size=120, start=(0.0, 0.0, 0.0)):
    """A core with the pose graph's submaps (no loop detector: nothing corrects by itself) run along ``route``."""
    bvu = BVU(FrameIsTheMap(), GatedMerge(), map_extent=EXTENT, map_size=N)
    corr = PoseGraphCorrection(ViewRegistration(EXTENT, fraction=1.0), PoseGraph(every=EVERY), submap_dtype=dtype)
    core = ESMNCore(bvu, FrameCode(), build_memory("world", size, CELL, 8, True, map_channels=2), None, corr,
                    write_window=write_window)
    core.reset(start)
    g = torch.Generator().manual_seed(seed)
    for d in route:
        core.step(_frame(g), torch.tensor(d, dtype=torch.float32)[None])
    return core


#: out 12 cells, a quarter turn, 4 cells, a half turn, back: the submaps overlap where the route returns
LOOP = [np.zeros(3)] + [FWD] * 12 + [LEFT] + [FWD] * 4 + [LEFT, LEFT] + [FWD] * 4 + [LEFT] + [FWD] * 8


def _mean_oracle(store, shape) -> tuple[np.ndarray, np.ndarray]:
    """numpy: per cell sum C_j m_j / (sum C_j + eps) and sum C_j over the (unmoved) submaps' patches."""
    num, den = np.zeros(shape), np.zeros(shape)
    for s in store.submaps:
        r0, c0, p = store._data(s)
        p = p.double().numpy()
        num[r0:r0 + p.shape[1], c0:c0 + p.shape[2]] += p[1] * p[0]
        den[r0:r0 + p.shape[1], c0:c0 + p.shape[2]] += p[1]
    return num / (den + store.eps), den


@pytest.mark.parametrize("dtype,tol", [("float32", 1e-5), ("float16", 2e-3)])
def test_without_a_correction_the_composed_map_is_the_map_the_memory_drew(dtype, tol):
    core = _run(LOOP, dtype)
    store, mem = core.correction.submaps, core.memory
    assert len(store.submaps) == -(-len(LOOP) // EVERY) and store.submaps[0].patch.dtype == getattr(torch, dtype)
    drawn = mem.world_map(0).clone(), mem.world_map(1).clone()
    m, c = _mean_oracle(store, drawn[0].shape[-2:])
    store.compose(mem, [(0, mem.height, 0, mem.width)])
    assert store.last_sampled == list(range(len(store.submaps)))
    np.testing.assert_allclose(mem.world_map(0)[0].numpy(), m, atol=1e-6, rtol=1e-6)  # the rule, as numpy has it
    np.testing.assert_allclose(mem.world_map(1)[0].numpy(), c, rtol=1e-6, atol=1e-6)
    # ... and the map the memory drew step by step (the gated merge is a confidence-weighted mean)
    torch.testing.assert_close(mem.world_map(0), drawn[0], atol=tol, rtol=0)
    torch.testing.assert_close(mem.world_map(1), drawn[1], atol=0, rtol=tol)
    assert drawn[0].abs().sum() > 100  # the route drew something


def test_a_route_faster_than_a_submap_grid_splits_the_interval_and_composes_the_same():
    route = [np.zeros(3)] + [3 * FWD] * 10 + [LEFT] + [3 * FWD] * 6   # 0.75 m a step
    core = _run(route, size=160)
    store, mem = core.correction.submaps, core.memory
    assert len(store.submaps) > -(-len(route) // EVERY)
    drawn = mem.world_map(0).clone()
    store.compose(mem, [(0, mem.height, 0, mem.width)])
    torch.testing.assert_close(mem.world_map(0), drawn, atol=1e-5, rtol=0)


def test_a_merge_without_confidence_composes_by_coverage():
    """tanh (K = 1): each submap keeps a coverage channel, and the composed belief is the mean of the submaps that
    wrote a cell (numpy oracle); the second map channel of the memory is not touched."""
    bvu = BVU(FrameIsTheMap(), TanhMerge(), map_extent=EXTENT, map_size=N)
    corr = PoseGraphCorrection(ViewRegistration(EXTENT, fraction=1.0), PoseGraph(every=EVERY), submap_dtype="float32")
    core = ESMNCore(bvu, FrameCode(), build_memory("expandable", 120, CELL, 8, False, map_channels=2), None, corr)
    core.reset()
    g = torch.Generator().manual_seed(3)
    for d in LOOP:
        core.step(_frame(g), torch.tensor(d, dtype=torch.float32)[None])
    store, mem = corr.submaps, core.memory
    cov = torch.cat([store._data(s)[2][1].flatten() for s in store.submaps])
    assert store.submaps[0].patch.shape[0] == 2 and ((cov - cov.round()).abs() < 1e-5).all() and cov.max() > 0.5
    box = mem.bounds()
    second = mem.read_region(*box, 1, 2).clone()
    num, den = np.zeros((box[1] - box[0], box[3] - box[2])), np.zeros((box[1] - box[0], box[3] - box[2]))
    for s in store.submaps:
        r0, c0, p = store._data(s)
        p = p.double().numpy()
        num[r0 - box[0]:r0 - box[0] + p.shape[1], c0 - box[2]:c0 - box[2] + p.shape[2]] += p[1] * p[0]
        den[r0 - box[0]:r0 - box[0] + p.shape[1], c0 - box[2]:c0 - box[2] + p.shape[2]] += p[1]
    store.compose(mem, [box])
    np.testing.assert_allclose(mem.read_region(*box, 0, 1)[0, 0].numpy(), num / (den + store.eps), atol=1e-6)
    assert torch.equal(mem.read_region(*box, 1, 2), second)


def test_submaps_follow_a_write_window_and_keep_less_than_the_observations():
    core = _run(LOOP, "float16", write_window=16)
    store, mem = core.correction.submaps, core.memory
    drawn = mem.world_map(0).clone()
    store.compose(mem, [(0, mem.height, 0, mem.width)])
    torch.testing.assert_close(mem.world_map(0), drawn, atol=2e-3, rtol=0)
    assert not hasattr(core.correction, "observed") or not core.correction.observed
    observations = len(LOOP) * (2 * N * N * 4 + 8 * 4)  # value + conf float32 and the embedding, per step
    assert store.nbytes() < observations / 4


def _tail_moved(poses: np.ndarray, first: int, fix: np.ndarray) -> np.ndarray:
    """The poses of steps >= first moved rigidly by ``fix`` (a world-frame motion about the pose of ``first``)."""
    out = poses.copy()
    pivot = poses[first]
    out[first:] = G.compose(G.compose(pivot, fix), G.relative(pivot, poses[first:]))
    return out


def test_a_correction_moves_only_the_submaps_whose_keyframes_moved_and_nothing_outside_their_footprints():
    route = [np.zeros(3)] + [FWD] * 47 + [LEFT] + [FWD] * 16   # 65 steps: 17 submaps
    core = _run(route)
    corr, store, mem = core.correction, core.correction.submaps, core.memory
    before = mem.read_region(0, mem.height, 0, mem.width)
    poses = corr.graph.poses()
    first = 14 * EVERY                                        # keyframes 14, 15, 16 move
    fix = np.array([0.3, -0.2, np.radians(7.0)])
    corr.redraw(core, _tail_moved(poses, first, fix))
    assert store.last_moved == [14, 15, 16]
    after = mem.read_region(0, mem.height, 0, mem.width)
    inside = torch.zeros(mem.height, mem.width, dtype=torch.bool)
    for r0, r1, c0, c1 in store.last_boxes:
        inside[max(r0, 0):r1, max(c0, 0):c1] = True
    assert torch.equal(before[..., ~inside], after[..., ~inside])   # bit-identical outside the affected area
    assert not torch.equal(before[..., inside], after[..., inside])
    # the affected area is the moved submaps' old and new footprints (oracle: their patches' corners moved by fix)
    allowed = torch.zeros_like(inside)
    for j in (14, 15, 16):
        s = store.submaps[j]
        r0, c0, p = store._data(s)
        allowed[r0:r0 + p.shape[1], c0:c0 + p.shape[2]] = True
        uv = np.array([[r0, c0], [r0, c0 + p.shape[2]], [r0 + p.shape[1], c0], [r0 + p.shape[1], c0 + p.shape[2]]])
        q = G.world_to_grid(G.agent_to_world(G.compose(poses[first], fix), G.world_to_agent(
            poses[first], G.grid_to_world(uv, mem.origin, CELL))), mem.origin, CELL)
        allowed[int(q[:, 0].min()) - 3:int(q[:, 0].max()) + 3, int(q[:, 1].min()) - 3:int(q[:, 1].max()) + 3] = True
    assert not (inside & ~allowed).any()
    # the re-composition read the moved submaps and only those of the others that overlap the area
    assert set(store.last_sampled) >= {14, 15, 16} and len(store.last_sampled) < len(store.submaps)
    for j in set(store.last_sampled) - {14, 15, 16}:
        r0, c0, p = store._data(store.submaps[j])
        assert allowed[r0:r0 + p.shape[1], c0:c0 + p.shape[2]].any()
    # the head went with the trajectory
    np.testing.assert_allclose(core.pose, _tail_moved(poses, first, fix)[-1])


@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0), (3.1, -1.7, 0.7)])
def test_a_loop_edge_moves_only_the_keyframes_after_it(start):
    """Also when the HDU's frame is not the memory's (a start pose the memory was not anchored at)."""
    route = [np.zeros(3)] + [FWD] * 63                        # 16 keyframes in a line
    core = _run(route, start=start)
    before = core.memory.read_region(0, core.memory.height, 0, core.memory.width)
    core.correction.redraw(core, core.correction.graph.poses())  # the trajectory as it is: nothing moves
    assert core.correction.submaps.last_moved == []
    assert torch.equal(core.memory.read_region(0, core.memory.height, 0, core.memory.width), before)
    corr, store = core.correction, core.correction.submaps
    g = corr.graph
    a, t = 44, 63                                            # a loop edge: t is 0.3 m further than odometry says
    g.add_loop(a, t, G.compose(G.relative(g.odometry_pose(a), g.odometry_pose(t)), np.array([0.3, 0.0, 0.0])))
    assert g.optimize() == 1
    poses = g.poses()
    corr.redraw(core, poses)
    moved = store.last_moved
    # the graph bends only the keyframes after a's; of those, the submaps that moved more than the tolerance
    shift = [np.hypot(*(poses[s.first, :2] - g.odometry_pose(s.first)[:2])) / CELL for s in store.submaps]
    assert moved and min(moved) > a // EVERY and moved == list(range(min(moved), len(store.submaps)))
    assert all(shift[j] <= store.tol for j in range(len(shift)) if j not in moved)


def _quarter_turn_oracle(patch: np.ndarray, r0: int, c0: int, pivot_uv, shift_uv, shape) -> np.ndarray:
    """The patch (h, w) turned a quarter counter-clockwise (world) about grid corner ``pivot_uv`` then shifted
    by whole cells: cell centre (u, v) goes to (pu - (v - pv), pv + (u - pu)) + shift."""
    out = np.zeros(shape)
    pu, pv = pivot_uv
    for r in range(patch.shape[0]):
        for c in range(patch.shape[1]):
            u, v = r0 + r + 0.5, c0 + c + 0.5
            nu, nv = pu - (v - pv) + shift_uv[0], pv + (u - pu) + shift_uv[1]
            out[int(np.floor(nu)), int(np.floor(nv))] = patch[r, c]
    return out


def test_a_rigidly_moved_submap_is_the_submap_resampled_at_its_new_pose():
    core = _run([np.zeros(3), FWD, FWD, FWD], size=100)      # one submap, alone in the memory
    corr, store, mem = core.correction, core.correction.submaps, core.memory
    (sub,) = store.submaps
    r0, c0, patch = store._data(sub)
    patch = patch.double().numpy()
    belief = patch[0] * patch[1] / (patch[1] + store.eps)
    emb_cell = mem.read_region(0, mem.height, 0, mem.width, mem.map_channels)[0, -1].nonzero().tolist()
    poses = corr.graph.poses()
    # a quarter turn about the keyframe (on a grid corner) and 3 cells north, 2 east: cell centres onto centres
    fix = np.array([0.0, 0.0, np.pi / 2])
    moved = _tail_moved(poses, 0, fix)
    moved[:, :2] += [2 * CELL, 3 * CELL]
    corr.redraw(core, moved)
    assert store.last_moved == [0]
    pivot = G.world_to_grid(poses[0, :2], mem.origin, CELL)
    want = _quarter_turn_oracle(belief, r0, c0, pivot, (-3, 2), (mem.height, mem.width))
    assert want.sum() > 50 and not np.allclose(want, mem.world_map(0)[0].numpy().T)  # drawn, and not symmetric
    np.testing.assert_allclose(mem.world_map(0)[0].numpy(), want, atol=1e-5)
    # the embeddings went with it: the visit marks are the old ones' images
    visits = mem.read_region(0, mem.height, 0, mem.width, mem.map_channels)[0, -1]
    mark = np.zeros((len(emb_cell), 2))
    for i, (r, c) in enumerate(emb_cell):
        mark[i] = [pivot[0] - (c + 0.5 - pivot[1]) - 3, pivot[1] + (r + 0.5 - pivot[0]) + 2]
    assert emb_cell and sorted(visits.nonzero().tolist()) == sorted(np.floor(mark).astype(int).tolist())

    # a general motion: bilinear values where the nearest submap cell was written (scipy's map_coordinates)
    core = _run([np.zeros(3), FWD, FWD, FWD], size=100)
    corr, store, mem = core.correction, core.correction.submaps, core.memory
    fix = np.array([0.13, -0.31, np.radians(23.0)])
    corr.redraw(core, _tail_moved(poses, 0, fix))
    uu, vv = np.meshgrid(np.arange(mem.height) + 0.5, np.arange(mem.width) + 0.5, indexing="ij")
    q = G.grid_to_world(np.stack([uu, vv], -1), mem.origin, CELL)
    src = G.world_to_grid(G.agent_to_world(poses[0], G.world_to_agent(G.compose(poses[0], fix), q)),
                          mem.origin, CELL) - [r0, c0] - 0.5
    near = map_coordinates((patch[1] > 0).astype(float), [src[..., 0], src[..., 1]], order=0, mode="grid-constant")
    cm = near * map_coordinates(patch[1] * patch[0], [src[..., 0], src[..., 1]], order=1, mode="grid-constant")
    c = near * map_coordinates(patch[1], [src[..., 0], src[..., 1]], order=1, mode="grid-constant")
    rim = map_coordinates(patch[1], [src[..., 0], src[..., 1]], order=1, mode="grid-constant") > 0
    assert 0 < near.sum() < rim.sum()  # the mask does cut the bilinear rim
    np.testing.assert_allclose(mem.world_map(1)[0].numpy(), c, atol=1e-4, rtol=1e-5)
    np.testing.assert_allclose(mem.world_map(0)[0].numpy(), cm / (c + store.eps), atol=1e-4)


def test_the_redraw_is_chosen_by_name_and_checked():
    s = CorrectionSettings(corrector="posegraph", corrector_kwargs={"every": 4, "redraw": "replay"})
    pg = build_correction(s, None, EXTENT)
    assert pg.mode == "replay" and pg.graph.every == 4
    pg = build_correction(CorrectionSettings(corrector="posegraph", corrector_kwargs={"submap_keyframes": 2}), None,
                          EXTENT)
    assert pg.mode == "submaps" and pg.submap_keyframes == 2
    for kw, key in (({"redraw": "all"}, "redraw"), ({"submap_keyframes": 0}, "submap_keyframes"),
                    ({"submap_dtype": "int8"}, "submap_dtype")):
        with pytest.raises(ValueError, match=key):
            build_correction(CorrectionSettings(corrector="posegraph", corrector_kwargs=kw), None, EXTENT)
    core = _run([np.zeros(3), FWD])
    with pytest.raises(ValueError, match="redraw='replay'"):
        core.correction.replay(core, core.correction.graph.poses())
