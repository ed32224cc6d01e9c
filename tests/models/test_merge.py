"""Merge rules U against hand computations."""
from __future__ import annotations

import math

import pytest
import torch

from esm_lit.models import ClampMerge, GatedMerge, TanhMerge, build_merge


def t(*v):
    return torch.tensor(v, dtype=torch.float64).view(1, 1, len(v))


def test_tanh_merge_eq2_by_hand():
    prev, val = t(0.0, 0.5, 1.0), t(-2.0, 0.0, 3.0)
    lit = TanhMerge(lam=0.3, value_activation="none")(prev, val)
    expect = [math.tanh(0.3 * v + 0.7 * p) for p, v in [(0, -2), (0.5, 0), (1, 3)]]
    torch.testing.assert_close(lit, torch.tensor(expect, dtype=torch.float64).view(1, 1, 3))
    sp = TanhMerge(lam=0.5)(prev, val)
    expect = [math.tanh(0.5 * math.log1p(math.exp(v)) + 0.5 * p) for p, v in [(0, -2), (0.5, 0), (1, 3)]]
    torch.testing.assert_close(sp, torch.tensor(expect, dtype=torch.float64).view(1, 1, 3))


def test_tanh_merge_forgets_without_evidence():
    m, merge = torch.full((1, 1, 1), 0.9, dtype=torch.float64), TanhMerge(lam=0.5, value_activation="relu")
    for _ in range(5):
        m = merge(m, torch.zeros_like(m))
    assert m.item() < 0.9 * 0.5 ** 5 * 1.01 and m.item() > 0


def test_tanh_learned_lambda_gets_gradient():
    merge = TanhMerge(lam=0.5, learn_lam=True)
    merge(torch.rand(2, 4, 4), torch.randn(2, 4, 4)).sum().backward()
    assert merge.lam_logit.grad is not None and merge.lam_logit.grad != 0
    assert TanhMerge(lam=0.2).lam.item() == pytest.approx(0.2)


def test_clamp_merge_authors_rule():
    prev, val = t(-0.5, 0.3, 0.8, 0.2), t(0.4, -1.0, 0.7, 0.1)
    out = ClampMerge()(prev, val)
    torch.testing.assert_close(out, t(0.4, 0.3, 1.0, 0.3))
    thr = ClampMerge(value_activation="threshold")(t(0.2, 0.2), t(0.1, -0.1))
    torch.testing.assert_close(thr, t(1.0, 0.2))


def test_gated_merge_running_average_by_hand():
    merge = GatedMerge()
    state = torch.zeros(1, 2, 1, 2, dtype=torch.float64)
    logits, confs = [(0.0, 2.0), (1.0, -1.0)], [(0.0, 1.0), (2.0, -3.0)]
    sig = lambda x: 1 / (1 + math.exp(-x))  # noqa: E731
    sp = lambda x: math.log1p(math.exp(x))  # noqa: E731
    m, c = [0.0, 0.0], [0.0, 0.0]
    for lv, cv in zip(logits, confs):
        state = merge(state, torch.tensor([lv], dtype=torch.float64).view(1, 1, 2),
                      torch.tensor([cv], dtype=torch.float64).view(1, 1, 2))
        for i in range(2):
            ci = sp(cv[i])
            m[i] = (c[i] * m[i] + ci * sig(lv[i])) / (c[i] + ci + 1e-6)
            c[i] += ci
    torch.testing.assert_close(state[0, 0, 0], torch.tensor(m, dtype=torch.float64))
    torch.testing.assert_close(state[0, 1, 0], torch.tensor(c, dtype=torch.float64))
    capped = GatedMerge(decay=0.5, c_max=0.7)(torch.tensor([[[[0.2]], [[1.0]]]]), torch.zeros(1, 1, 1))
    # C' = 0.5, c = softplus-free default 1 (no confidence), v = 0.5
    torch.testing.assert_close(capped[0, :, 0, 0], torch.tensor([(0.5 * 0.2 + 0.5) / (1.5 + 1e-6), 0.7]))


@pytest.mark.parametrize("name", ["tanh", "clamp", "gated"])
def test_single_is_merge_of_zero_state(name):
    merge = build_merge(name)
    val, conf = torch.randn(3, 8, 8), torch.randn(3, 8, 8)
    zero = torch.zeros(3, merge.state_channels, 8, 8)
    torch.testing.assert_close(merge.single(val, conf), merge(zero, val, conf)[:, 0])
    assert 0 <= merge.single(val, conf).min() and merge.single(val, conf).max() <= 1


def test_bad_merge_input():
    with pytest.raises(ValueError, match="choose one of"):
        build_merge("max")
    with pytest.raises(ValueError, match=r"\(B,2,N,N\)"):
        GatedMerge()(torch.zeros(1, 4, 4), torch.zeros(1, 4, 4))
    with pytest.raises(ValueError, match="lam"):
        TanhMerge(lam=1.5)


def test_gated_lambda_is_eq2_mix_at_equal_confidence():
    """C' = c: m_t = lam * sigmoid(m') + (1 - lam) * S(m_{t-1}), the convex mix inside Eq. 2's tanh."""
    prev_m, logit = 0.2, 1.5
    v = 1 / (1 + math.exp(-logit))
    c = math.log1p(math.exp(0.3))  # softplus of the confidence logit
    state = torch.tensor([[[[prev_m]], [[c]]]], dtype=torch.float64)
    for lam in (0.1, 0.5, 0.9):
        out = GatedMerge(lam=lam, eps=0.0)(state, torch.full((1, 1, 1), logit, dtype=torch.float64),
                                           torch.full((1, 1, 1), 0.3, dtype=torch.float64))
        assert out[0, 0, 0, 0].item() == pytest.approx(lam * v + (1 - lam) * prev_m, rel=1e-6)  # lam in float32
        assert out[0, 1, 0, 0].item() == pytest.approx(2 * c, rel=1e-12)  # confidence accumulates as before


def test_gated_lambda_changes_the_update_but_not_the_first_observation():
    torch.manual_seed(0)
    prev = torch.stack([torch.rand(2, 8, 8), 2 * torch.rand(2, 8, 8)], dim=1)
    val, conf = torch.randn(2, 8, 8), torch.randn(2, 8, 8)
    lo, hi = GatedMerge(lam=0.2), GatedMerge(lam=0.8)
    assert (lo(prev, val, conf)[:, 0] - hi(prev, val, conf)[:, 0]).abs().max() > 0.05
    for m in (lo, hi):  # sigmoid(m') up to eps / (2 lam c)
        torch.testing.assert_close(m.single(val, conf), torch.sigmoid(val), atol=1e-4, rtol=0)
    assert GatedMerge().lam.item() == pytest.approx(0.5) and GatedMerge(lam=None).lam.item() == pytest.approx(0.5)
    assert "lam_logit" in GatedMerge().state_dict()  # travels with the weights, as TanhMerge's


def test_gated_learned_lambda_gets_gradient():
    merge = GatedMerge(lam=0.3, learn_lam=True)
    prev = torch.stack([torch.rand(2, 4, 4), torch.ones(2, 4, 4)], dim=1)
    merge(prev, torch.randn(2, 4, 4), torch.randn(2, 4, 4))[:, 0].sum().backward()
    assert merge.lam_logit.grad is not None and merge.lam_logit.grad != 0
    assert merge.lam.item() == pytest.approx(0.3)


def test_merge_settings_it_does_not_take_fail_naming_the_key():
    with pytest.raises(ValueError, match=r"merge='clamp' does not take \['lam'\]"):
        build_merge("clamp", lam=0.3)
    with pytest.raises(ValueError, match=r"merge='gated' does not take \['value_activation'\]"):
        build_merge("gated", value_activation="relu")
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match="lam="):
            GatedMerge(lam=bad)
    assert TanhMerge(lam=None).lam.item() == pytest.approx(0.5)
