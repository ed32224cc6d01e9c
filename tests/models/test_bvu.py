"""BVU recurrence: S is the identity for zero motion, known shifts move the map, gradients flow, blur vs u."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from esm_lit import geometry as G
from esm_lit.models import BVU, ClampMerge, PaperMapper, build_mapper, build_merge, warp_roundtrip

N, EXTENT = 32, 7.68
CELL = EXTENT / N


def silent_bvu(u=1):
    """A BVU whose mapper adds nothing (last layer zero weights, bias -10 -> ReLU 0): step == warp."""
    mapper = PaperMapper(image_size=32, width=8, hidden=16)
    last = mapper.decoder[-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.constant_(last.bias, -10.0)
    return BVU(mapper, ClampMerge(), EXTENT, N, state_upsample=u).eval()


def step_map(bvu, m, delta):
    state = bvu.make_state(torch.as_tensor(m, dtype=torch.float32)[None])
    d = torch.tensor([delta], dtype=torch.float64)
    return bvu.step(state, torch.zeros(1, 3, 32, 32), d)[1][0].detach().numpy()


@pytest.mark.parametrize("u", [1, 2])
def test_zero_motion_is_identity(u):
    m = np.random.default_rng(0).uniform(0, 1, (N, N))
    np.testing.assert_allclose(step_map(silent_bvu(u), m, (0, 0, 0)), m, atol=1e-5)


@pytest.mark.parametrize("u", [1, 2])
def test_forward_and_left_moves_shift_by_whole_cells(u):
    m = np.random.default_rng(1).uniform(0, 1, (N, N))
    out = step_map(silent_bvu(u), m, (2 * CELL, 3 * CELL, 0.0))
    # moving forward 2 cells: the world slides down 2 rows; moving left 3 cells: it slides right 3 columns
    np.testing.assert_allclose(out[2:, 3:], m[:-2, :-3], atol=1e-5)
    np.testing.assert_allclose(out[:2], 0, atol=1e-6)
    np.testing.assert_allclose(out[:, :3], 0, atol=1e-6)


def test_left_turn_rotates_map_clockwise():
    m = np.random.default_rng(2).uniform(0, 1, (N, N))
    out = step_map(silent_bvu(), m, (0.0, 0.0, np.pi / 2))
    # what was ahead (up) is on the agent's right after turning left by 90 degrees
    np.testing.assert_allclose(out, np.rot90(m, k=-1), atol=1e-5)


@pytest.mark.parametrize("merge", ["tanh", "clamp", "gated"])
def test_unroll_shapes_and_gradients(merge):
    torch.manual_seed(0)
    mapper = build_mapper("small", image_size=32, confidence=merge == "gated")
    bvu = BVU(mapper, build_merge(merge), EXTENT, N, state_upsample=2)
    frames = torch.rand(2, 4, 3, 32, 32) * 2 - 1
    deltas = torch.tensor([[0.0, 0.0, 0.0], [0.1, 0.0, 0.1], [0.05, 0.05, -0.1], [0.1, -0.02, 0.0]]
                          ).expand(2, 4, 3).clone().requires_grad_(True)
    beliefs, state = bvu(frames, deltas)
    assert beliefs.shape == (2, 4, N, N) and state.shape == (2, bvu.state_channels, 2 * N, 2 * N)
    assert 0 <= beliefs.min() and beliefs.max() <= 1
    ((beliefs[:, -1] - 0.5) ** 2).mean().backward()
    grads = [p.grad for p in mapper.parameters()]
    assert all(g is not None for g in grads) and mapper.encoder[0][0].weight.grad.abs().sum() > 0
    assert deltas.grad is not None and deltas.grad[:, 1:].abs().sum() > 0  # through the spatial transformer


def test_predict_single_equals_first_step_and_teacher_forcing():
    torch.manual_seed(0)
    bvu = BVU(build_mapper("small", image_size=32), build_merge("tanh"), EXTENT, N, state_upsample=2).eval()
    frames = torch.rand(3, 2, 3, 32, 32)
    zero = torch.zeros(3, 3)
    _, b0 = bvu.step(bvu.init_state(3), frames[:, 0], zero)
    torch.testing.assert_close(bvu.predict_single(frames[:, 0]), b0)
    gt_prev = torch.rand(3, 2, N, N)
    beliefs, _ = bvu(frames, torch.zeros(3, 2, 3), teacher_prev=gt_prev)
    _, b1 = bvu.step(bvu.make_state(gt_prev[:, 1]), frames[:, 1], zero)
    torch.testing.assert_close(beliefs[:, 1], b1)


def test_bad_shapes_raise():
    bvu = silent_bvu()
    with pytest.raises(ValueError, match=r"\(B,T,3\)"):
        bvu(torch.zeros(1, 2, 3, 32, 32), torch.zeros(1, 3, 3))
    with pytest.raises(ValueError, match="map_size"):
        BVU(PaperMapper(map_size=16), ClampMerge(), map_size=32)


def test_finer_state_blurs_less_on_a_random_walk():
    rng = np.random.default_rng(0)
    blocks = (rng.uniform(size=(4, N // 4, N // 4)) > 0.5).astype(np.float32)  # sharp 4-cell structures
    m = torch.as_tensor(blocks.repeat(4, 1).repeat(4, 2))
    walk = np.stack([rng.uniform(0, 0.1, 30), rng.uniform(-0.05, 0.05, 30), rng.uniform(-0.17, 0.17, 30)], 1)
    reach = np.hypot(*G.integrate(walk)[:, :2].T).max()  # farthest the agent gets, metres
    half = int((EXTENT / 2 - reach) / CELL) - 1  # cells that never leave the map
    assert half >= 4
    inner = slice(N // 2 - half, N // 2 + half)
    err = {u: ((warp_roundtrip(m, torch.as_tensor(walk), EXTENT, u) - m)[:, inner, inner] ** 2).mean().item()
           for u in (1, 4)}
    assert err[4] < 0.5 * err[1]  # measured: 0.037 vs 0.165 (bench: models.warp_blur_*)
