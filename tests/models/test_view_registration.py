"""ViewRegistration: recovers a known relative pose between two per-frame maps; the ESMN core corrects its pose on
a loop closure with it (an out-and-back route with a biased HDU)."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from esm_lit import geometry as G
from esm_lit.models import BVU
from esm_lit.models.merge import GatedMerge
from esm_lit.models.pose_graph import PoseGraph
from esm_lit.models.view_registration import ViewRegistration
from esm_lit.runtime.core import ESMNCore
from esm_lit.runtime.corrections import NoCorrection, PoseGraphCorrection, RegistrationCorrection
from esm_lit.runtime.parts import build_memory
from esm_lit.runtime.loop_closure import LoopClosureDetector
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "runtime"))
from stub_nets import FrameCode, FrameIsTheMap  # noqa: E402

EXTENT = 7.68


def _view(seed: int = 0) -> torch.Tensor:
    """A free-space pattern ahead of the agent (rows 0-15 = forward half of a 32 x 32 map), asymmetric."""
    g = torch.Generator().manual_seed(seed)
    v = torch.zeros(32, 32)
    v[2:16, 6:26] = (torch.rand(14, 20, generator=g) > 0.4).float()
    v[10:16, 14:18] = 1.0
    return v


@pytest.mark.parametrize("true_eps", [(0.24, -0.48, np.radians(6.0)), (-0.72, 0.24, np.radians(-14.0))])
def test_registration_recovers_the_relative_pose_the_hdu_got_wrong(true_eps):
    ref = _view()
    truth = np.array([0.3, 0.1, np.radians(4.0)])             # pose of t in the frame of a
    cur = G.warp_map(ref[None], truth[None], EXTENT)[0]        # what the same place looks like from t
    hdu = G.compose(truth, G.invert(np.asarray(true_eps)))    # the HDU's estimate is off by true_eps
    reg = ViewRegistration(EXTENT, fraction=1.0)
    res = reg(ref, cur, hdu)
    err = G.relative(truth, res.rel)
    assert res.accepted and res.score > res.score_before
    assert np.hypot(*err[:2]) < 0.25 and abs(np.degrees(err[2])) < 2.5  # within one grid step
    # the correction puts t where the registration says, a quarter of the way with fraction 0.25
    pose_a, pose_t = np.array([1.0, 2.0, 0.5]), G.compose(np.array([1.0, 2.0, 0.5]), hdu)
    c = reg.correction(pose_t, pose_a, res)
    np.testing.assert_allclose(G.compose(pose_t, c), G.compose(pose_a, res.rel), atol=1e-9)
    np.testing.assert_allclose(ViewRegistration(EXTENT, fraction=0.25).correction(pose_t, pose_a, res), c / 4)


def test_empty_views_and_bad_settings():
    reg = ViewRegistration(EXTENT)
    res = reg(torch.zeros(32, 32), _view(), np.zeros(3))
    assert not res.accepted and np.array_equal(res.rel, np.zeros(3))
    for kw, key in ((dict(fraction=0.0), "fraction"), (dict(min_score=2.0), "min_score"),
                    (dict(shift_step_m=0.0), "shift_step_m"), (dict(max_turn_deg=-1.0), "max_turn_deg")):
        with pytest.raises(ValueError, match=key):
            ViewRegistration(EXTENT, **kw)


V1 = _view(1)
HOME = torch.stack([2 * V1 - 1, torch.ones(32, 32), torch.ones(32, 32)])[None]     # the view at home, code +1
FWD, TURN = np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.0, np.radians(10.0)])
ROUTE = [np.zeros(3)] + [FWD] * 30 + [TURN] * 18 + [FWD] * 30 + [TURN] * 18          # out, about turn, back
BIASED = [d + np.array([0.0, 0.0, np.radians(0.6)]) * (d[2] != 0) for d in ROUTE]  # the HDU over-turns


def _frames(seed: int = 2) -> list[torch.Tensor]:
    """The home view at the first and last step; in between empty views, each with a code of its own (no two
    blank steps look like the same place)."""
    g = torch.Generator().manual_seed(seed)
    blank = [torch.stack([-torch.ones(32, 32), torch.ones(32, 32), 4 * torch.rand(32, 32, generator=g) - 2])[None]
             for _ in ROUTE]
    return [HOME if t in (0, len(ROUTE) - 1) else blank[t] for t in range(len(ROUTE))]


def _core(kind: str, redraw: str = "submaps") -> ESMNCore:
    bvu = BVU(FrameIsTheMap(), GatedMerge(), map_extent=EXTENT, map_size=32)
    det = LoopClosureDetector(lambda q, m: m[:, 0], radius_m=3.0, recent_window=40, alpha=0.9)
    correction = {"none": NoCorrection, "register": lambda: RegistrationCorrection(ViewRegistration(EXTENT,
                                                                                                    fraction=1.0)),
                  "posegraph": lambda: PoseGraphCorrection(ViewRegistration(EXTENT, fraction=1.0),
                                                           PoseGraph(every=4), redraw=redraw)}[kind]()
    return ESMNCore(bvu, FrameCode(), build_memory("world", 100, EXTENT / 32, 8, False, map_channels=2), det,
                    correction, store_embeddings=False)


def test_the_core_corrects_its_pose_on_a_loop_closure():
    out = {}
    for kind in ("none", "register", "posegraph"):
        core = _core(kind)
        core.reset()
        for frame, d in zip(_frames(), BIASED):
            core.step(frame, torch.tensor(d, dtype=torch.float32)[None])
        truth = G.integrate(np.array(ROUTE))
        err = G.relative(truth[-1], core.pose)
        out[kind] = (np.hypot(*err[:2]), abs(np.degrees(err[2])), core, truth)
    assert out["none"][1] > 15.0  # 36 turn steps x 0.6 deg of bias
    for kind in ("register", "posegraph"):
        assert [m.match for m in out[kind][2].matches] == [0]  # the return recognised home
        assert out[kind][2].corrections == [len(ROUTE) - 1]
        assert out[kind][0] < 0.25 and out[kind][1] < 2.5  # back where it truly is, up to the grid step
    # the pose graph also straightens the way there and back: the far end moves towards the truth
    core, truth = out["posegraph"][2], out["posegraph"][3]
    dead = G.integrate(np.array(BIASED))
    far = 70  # on the way back
    e_dead, e_graph = (np.hypot(*G.relative(truth[far], p[far])[:2]) for p in (dead,
                                                                                core.correction.graph.poses()))
    assert e_graph < 0.5 * e_dead


def test_the_pose_graph_redraw_is_the_map_drawn_on_those_poses():
    """Redrawing the memory on a trajectory (the replay oracle) equals running the BVU and memory along it from the
    start."""
    frames, truth = _frames(), G.integrate(np.array(ROUTE))
    core = _core("posegraph", redraw="replay")
    core.reset()
    for frame, d in zip(frames[:-1], BIASED[:-1]):  # no loop closure yet: the map is drawn on the biased poses
        core.step(frame, torch.tensor(d, dtype=torch.float32)[None])
    core.correction.redraw(core, truth[:-1])
    ref = _core("none")
    ref.reset()
    for frame, d in zip(frames[:-1], G.deltas_from_poses(truth[:-1])):
        ref.step(frame, torch.tensor(d, dtype=torch.float32)[None])
    np.testing.assert_allclose(core.pose, ref.pose, atol=1e-6)
    assert (ref.memory.world_map() - core.memory.world_map()).abs().max() < 1e-4
    torch.testing.assert_close(core.global_map(), ref.global_map(), atol=1e-4, rtol=0)


def test_posegraph_needs_registration_and_a_world_memory():
    bvu = BVU(FrameIsTheMap(), GatedMerge(), map_extent=EXTENT, map_size=32)
    with pytest.raises(ValueError, match="registration"):
        ESMNCore(bvu, FrameCode(), build_memory("world", 100, EXTENT / 32, 8, False, map_channels=2), None,
                 PoseGraphCorrection(None, PoseGraph()))
    with pytest.raises(ValueError, match="world-frame memory"):
        ESMNCore(bvu, FrameCode(), build_memory("egocentric", 100, EXTENT / 32, 8, False, map_channels=2), None,
                 PoseGraphCorrection(ViewRegistration(EXTENT), PoseGraph()))


def _offset_case(rng, seed):
    """A synthetic view, the view of the same place from a known pose and an HDU pose off by a known rigid
    offset (within the search range)."""
    ref = _view(seed)
    truth = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), np.radians(rng.uniform(-10, 10))])
    cur = G.warp_map(ref[None], truth[None], EXTENT)[0]
    eps = np.array([rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), np.radians(rng.uniform(-25, 25))])
    return ref, cur, G.compose(truth, G.invert(eps)), truth


def test_chunking_keeps_the_grid_result():
    """The candidates scored in chunks give the grid's scores and answer (one chunk of every candidate)."""
    rng = np.random.default_rng(3)
    whole, chunked = ViewRegistration(EXTENT, chunk=10 ** 6), ViewRegistration(EXTENT, chunk=1000)
    for seed in range(2):
        ref, cur, hdu, _ = _offset_case(rng, seed)
        rel = G.compose(hdu[None], whole.eps)
        torch.testing.assert_close(chunked._scores(ref[None], cur, rel), whole._scores(ref[None], cur, rel),
                                   atol=1e-6, rtol=0)
        a, b = whole(ref, cur, hdu), chunked(ref, cur, hdu)
        assert a.accepted == b.accepted and abs(a.score - b.score) < 1e-6
        np.testing.assert_array_equal(a.rel, b.rel)


def _within_a_step(a, b, reg, steps: int = 1) -> bool:
    """Whether poses a and b (3,) differ by at most ``steps`` grid steps of ``reg`` on each axis."""
    d, step = G.relative(a, b), reg.eps[np.abs(reg.idx).sum(1) == 1]
    shift, turn = np.abs(step[:, :2]).max(), np.abs(step[:, 2]).max()
    return max(abs(d[0]), abs(d[1])) <= steps * shift * 1.01 and abs(d[2]) <= steps * turn * 1.01


def test_coarse_to_fine_finds_the_grid_answer(seed=0):
    """The full grid is the oracle: on random views with a known rigid offset (and on the cases above) the
    coarse-to-fine search finds the grid's best candidate, or one within a grid step whose score is within 0.02,
    with the same score before and the same accept decision; it scores far fewer candidates."""
    rng = np.random.default_rng(seed)
    grid = ViewRegistration(EXTENT, fraction=1.0)
    c2f = ViewRegistration(EXTENT, fraction=1.0, search="coarse_to_fine")
    assert len(c2f._coarse) + c2f.top_k * 5 * 3 * 3 < len(grid.eps) / 6
    cases = [_offset_case(rng, 10 * seed + i) for i in range(8)]
    truth = np.array([0.3, 0.1, np.radians(4.0)])
    for true_eps in [(0.24, -0.48, np.radians(6.0)), (-0.72, 0.24, np.radians(-14.0))]:
        cur = G.warp_map(_view()[None], truth[None], EXTENT)[0]
        cases.append((_view(), cur, G.compose(truth, G.invert(np.asarray(true_eps))), truth))
    same = 0
    for ref, cur, hdu, tru in cases:
        a, b = grid(ref, cur, hdu), c2f(ref, cur, hdu)
        assert a.accepted == b.accepted and b.accepted
        assert b.score_before == pytest.approx(a.score_before, abs=1e-6)
        assert b.score <= a.score + 1e-6  # never better than the exhaustive search
        same += bool(np.allclose(a.rel, b.rel))
        assert np.allclose(a.rel, b.rel) or (_within_a_step(a.rel, b.rel, grid) and a.score - b.score < 0.02)
        assert _within_a_step(tru, b.rel, grid, steps=2)  # the truth lies between grid candidates
    assert same >= len(cases) - 1


def test_coarse_to_fine_rejects_what_the_grid_rejects():
    """Two unrelated views: neither search accepts at a threshold the grid's best does not reach."""
    ref, cur = _view(5), torch.flip(_view(6), dims=[1])
    grid = ViewRegistration(EXTENT)
    a = grid(ref, cur, np.zeros(3))
    kw = dict(min_score=min(1.0, a.score + 1e-3))
    assert not ViewRegistration(EXTENT, **kw)(ref, cur, np.zeros(3)).accepted
    assert not ViewRegistration(EXTENT, search="coarse_to_fine", **kw)(ref, cur, np.zeros(3)).accepted


def test_bad_search_settings():
    for kw, key in ((dict(search="pyramid"), "search"), (dict(top_k=0), "top_k"), (dict(coarse_turn=1.5),
                                                                                      "coarse_turn"),
                    (dict(chunk=0), "chunk")):
        with pytest.raises(ValueError, match=key):
            ViewRegistration(EXTENT, **kw)
