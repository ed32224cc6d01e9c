"""Map corrector and global baselines: shapes, identity at init, gradients, capacity errors."""
from __future__ import annotations

import pytest
import torch

from esm_lit.models import CNN3DDirect, LSTMDirect, MapCorrector, build_mapper


def test_corrector_starts_as_identity_and_learns():
    torch.manual_seed(0)
    corr = MapCorrector(width=4, depth=2)
    past = torch.rand(2, 3, 40, 40)
    anchor, recalled = torch.rand(2, 32, 32), torch.rand(2, 32, 32)
    out = corr(anchor, recalled, past)
    assert out.shape == (2, 40, 40)
    torch.testing.assert_close(out, past[:, -1])  # zero-initialised residual head
    target = 0.5 * past[:, -1]  # learnable: halve the latest map
    opt = torch.optim.Adam(corr.parameters(), lr=1e-2)
    losses = []
    for _ in range(15):
        loss = ((corr(anchor, recalled, past) - target) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.9 * losses[0]
    assert corr(anchor, recalled, past[:, :1]).shape == (2, 40, 40)  # any number of past maps
    with pytest.raises(ValueError, match="anchor_local"):
        corr(torch.rand(3, 32, 32), recalled, past)


def test_lstm_direct_shapes_state_and_gradients():
    mapper = build_mapper("small", image_size=32)
    net = LSTMDirect(mapper, hidden=16, out_size=12)
    frames = torch.rand(2, 5, 3, 32, 32)
    maps, state = net(frames)
    assert maps.shape == (2, 5, 12, 12) and 0 <= maps.min() and maps.max() <= 1
    net.eval()
    whole, _ = net(frames)
    torch.testing.assert_close(net(frames[:, 3:], state=net(frames[:, :3])[1])[0], whole[:, 3:])  # chunked == whole
    net.train()
    maps.mean().backward()
    assert mapper.encoder[0][0].weight.grad.abs().sum() > 0


def test_cnn3d_direct_fixed_capacity():
    net = CNN3DDirect(n_frames=4, out_size=10, image_size=32, width=4, hidden=8)
    frames = torch.rand(2, 46, 3, 32, 32)
    sub = CNN3DDirect.every_kth(frames, 15)
    assert sub.shape[1] == 4
    out = net(sub)
    assert out.shape == (2, 10, 10) and 0 <= out.min() and out.max() <= 1
    with pytest.raises(ValueError, match="n_frames=4"):
        net(frames[:, :5])
