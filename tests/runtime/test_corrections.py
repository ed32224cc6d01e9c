"""The correction protocol of ESMNCore (runtime/corrections) and the memory contract the core relies on
(models/grid_memory.py: detach, move with a host copy, anchor, world_frame). Oracles: geometry.compose for the
poses, autograd flags, and a core run without the correction for what a correction must not change."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from esm_lit import geometry as G
from esm_lit.models import BVU
from esm_lit.models.merge import GatedMerge
from esm_lit.models.pose_graph import PoseGraph
from esm_lit.models.view_registration import ViewRegistration
from esm_lit.runtime.core import ESMNCore
from esm_lit.runtime.corrections import (CORRECTIONS, Correction, LearnedCorrection, NoCorrection,
                                         PoseGraphCorrection, RegistrationCorrection, build_correction)
from esm_lit.runtime.loop_closure import LoopClosureDetector
sys.path.insert(0, str(Path(__file__).resolve().parent))
from stub_nets import FrameCode, FrameIsTheMap  # noqa: E402
from esm_lit.runtime.parts import build_memory
from esm_lit.settings import CorrectionSettings

EXTENT = 7.68


class Recorder(Correction):
    """Records the calls; on its first match moves the agent by a fixed correction."""

    name = "recorder"
    shift = np.array([0.1, -0.05, 0.02])

    def __init__(self):
        super().__init__()
        self.calls: list[tuple] = []

    def bind(self, core):
        self.calls.append(("bind",))

    def reset(self, core):
        super().reset(core)
        self.calls.append(("reset", core.t))

    def observe(self, core, step):
        self.calls.append(("observe", step.t, step.match is not None, step.embedding is not None))

    def correct(self, core, step):
        self.calls.append(("correct", step.t))
        if step.match is not None and not self.steps:
            before = core.pose.copy()
            core.relocate(self.shift)
            np.testing.assert_allclose(core.pose, G.compose(before, self.shift))
            self.steps.append(step.t)
            return True
        return False


def _frames(n: int, seed: int = 0) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    home = torch.stack([torch.rand(32, 32, generator=g) * 2 - 1, torch.ones(32, 32), torch.ones(32, 32)])[None]
    out = [home]
    for _ in range(n - 2):
        out.append(torch.stack([-torch.ones(32, 32), torch.ones(32, 32), 4 * torch.rand(32, 32, generator=g) - 2])[None])
    return out + [home]


def _core(correction, memory="world", detector=True):
    bvu = BVU(FrameIsTheMap(), GatedMerge(), map_extent=EXTENT, map_size=32)
    det = LoopClosureDetector(lambda q, m: m[:, 0], radius_m=3.0, recent_window=5, alpha=0.9) if detector else None
    return ESMNCore(bvu, FrameCode(), build_memory(memory, 100, EXTENT / 32, 8, True, map_channels=2), det,
                    correction)


def test_the_core_calls_the_protocol_in_order_and_the_correction_moves_the_agent():
    rec = Recorder()
    core = _core(rec)
    assert rec.calls == [("bind",), ("reset", 0)]
    frames = _frames(12)
    for f in frames:
        out = core.step(f, torch.zeros(1, 3))
    steps = [c for c in rec.calls[2:]]
    assert steps[0::2] == [("observe", t, t == 11, True) for t in range(12)]  # the last step recalls the first
    assert steps[1::2] == [("correct", t) for t in range(12)]
    assert out["corrected"] and core.corrections == [11] and [m.match for m in core.matches] == [0]
    np.testing.assert_allclose(core.memory.pose[0], G.compose(core.memory.start_pose, Recorder.shift))
    core.reset()
    assert rec.calls[-1] == ("reset", 0) and core.corrections == []


def test_no_correction_is_the_default_and_changes_nothing():
    frames = _frames(12)
    a, b = _core(None), _core(NoCorrection())
    for f in frames:
        ra, rb = a.step(f, torch.tensor([[0.05, 0.0, 0.1]])), b.step(f, torch.tensor([[0.05, 0.0, 0.1]]))
        assert not ra["corrected"] and torch.equal(ra["local"], rb["local"])
    assert isinstance(a.correction, NoCorrection) and a.corrections == []
    torch.testing.assert_close(a.global_map(), b.global_map(), atol=0, rtol=0)


def test_the_registry_builds_each_correction_from_the_settings():
    s = CorrectionSettings(corrector="none")
    assert isinstance(build_correction(s, None, EXTENT), NoCorrection)
    net = nn.Identity()
    learned = build_correction(CorrectionSettings(corrector="3dcnn", history=2, history_every=8, correct_size=48,
                                                  correct_gap=5), net, EXTENT)
    assert isinstance(learned, LearnedCorrection) and learned.corrector is net
    assert (learned.history, learned.history_every, learned.correct_size, learned.correct_gap) == (2, 8, 48, 5)
    reg = build_correction(CorrectionSettings(corrector="register", corrector_kwargs={"fraction": 0.5},
                                              correct_gap=3), None, EXTENT)
    assert type(reg) is RegistrationCorrection and reg.registration.fraction == 0.5 and reg.correct_gap == 3
    pg = build_correction(CorrectionSettings(corrector="posegraph", corrector_kwargs={"every": 4, "min_score": 0.2}),
                          None, EXTENT)
    assert isinstance(pg, PoseGraphCorrection) and pg.graph.every == 4 and pg.registration.min_score == 0.2
    assert pg.registration.fraction == 1.0  # the pose graph applies whole corrections
    assert {n: c.name for n, (c, _) in CORRECTIONS.items()} == {n: n for n in CORRECTIONS}
    with pytest.raises(ValueError, match="corrector='bad'"):
        build_correction(CorrectionSettings(corrector="bad"), None, EXTENT)
    with pytest.raises(ValueError, match="3dcnn"):
        build_correction(CorrectionSettings(corrector="3dcnn"), None, EXTENT)
    with pytest.raises(ValueError, match="correct_gap"):
        RegistrationCorrection(ViewRegistration(EXTENT), correct_gap=-1)


def test_the_learned_correction_fits_its_window_to_the_memory():
    c = LearnedCorrection(nn.Identity(), correct_size=63)
    _core(c)
    assert c.correct_size == 62  # the memory's parity (100 cells)
    with pytest.raises(ValueError, match="correct_size=16"):
        _core(LearnedCorrection(nn.Identity(), correct_size=16))


def test_the_pose_graph_needs_a_world_frame_memory_that_holds_the_state():
    with pytest.raises(ValueError, match="world-frame memory"):
        _core(PoseGraphCorrection(ViewRegistration(EXTENT), PoseGraph()), memory="egocentric")
    _core(PoseGraphCorrection(ViewRegistration(EXTENT), PoseGraph()), memory="expandable")


@pytest.mark.parametrize("kind", ["world", "expandable", "egocentric"])
def test_memory_contract(kind):
    mem = build_memory(kind, 40, 0.24, 4, True, map_channels=1)
    assert mem.world_frame == (kind != "egocentric")
    d = torch.tensor([[0.3, -0.1, 0.2]], dtype=torch.float32)
    if mem.world_frame:
        twin = build_memory(kind, 40, 0.24, 4, True, map_channels=1)
        mem.move(d, host=d.double().numpy())
        twin.move(d)
        np.testing.assert_array_equal(mem.pose, twin.pose)
        mem.anchor((1.0, 2.0, 0.5), (-3.0, 4.0))
        mem.reset(1)
        np.testing.assert_array_equal(mem.pose[0], [1.0, 2.0, 0.5])
        np.testing.assert_array_equal(mem.origin, [-3.0, 4.0])
        mem.detach()  # nothing to cut: writes store detached values
    else:
        mem.anchor((1.0, 2.0, 0.5), (-3.0, 4.0))  # no world frame: nothing to anchor
        w = torch.ones(1, 40, 40, requires_grad=True)
        mem.write_local(w * 0.5)
        mem.move(d)
        assert mem.memory.requires_grad
        mem.detach()
        assert not mem.memory.requires_grad


def test_build_core_takes_a_corrector_module_as_the_learned_correction():
    from esm_lit.runtime.parts import build_core, build_parts

    h = dict(image_size=32, mapper_kwargs={"width": 8, "hidden": 32}, place_net="small", pu_dim=8,
             pu_kwargs={"width": 8, "hidden": 32}, memory_size=64, corrector="3dcnn",
             corrector_kwargs={"width": 4, "depth": 1})
    parts = build_parts(h)
    for named in ("3dcnn", "none"):  # "none" with a MapCorrector among the parts: the parts decide (as before)
        core = build_core(parts, {**h, "corrector": named})
        assert isinstance(core.correction, LearnedCorrection) and core.correction.corrector is parts["corrector"]
    assert isinstance(build_core({**parts, "corrector": None}, {**h, "corrector": "none"}).correction, NoCorrection)
    with pytest.raises(ValueError, match="exclude each other"):
        build_core(parts, {**h, "corrector": "register"})
