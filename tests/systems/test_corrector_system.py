"""CorrectorSystem: synthetic loop-closure samples (noise-free oracle), augmentation geometry, a training step."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from esm_lit.geometry import deltas_from_poses
from esm_lit.systems.corrector import CorrectorSystem, rotate_scale
from esm_lit.runtime.targets import world_windows

from ._batches import trainer

N, CELL = 16, 0.3
SET = dict(map_size=N, map_extent=N * CELL, global_size=48, history=3, history_every=10, recent_window=40,
           radius_m=1.0, samples_per_episode=3, width=4, depth=2)


def _loop_episode(T: int = 120) -> dict:
    a = np.linspace(0, 2 * np.pi * 1.1, T)
    pose = np.stack([2.0 * np.cos(a), 2.0 * np.sin(a), a + np.pi / 2], 1)
    rng = np.random.default_rng(0)
    world = torch.from_numpy((rng.uniform(size=(80, 80)) > 0.6).astype(np.float32))
    local = world_windows(world, pose, (-4.0, 4.0), 0.1, N, CELL)
    return {"pose": torch.tensor(pose, dtype=torch.float32)[None],
            "delta": torch.tensor(deltas_from_poses(pose), dtype=torch.float32)[None], "local_map": local[None]}


def test_noise_free_samples_need_no_correction():
    sys = CorrectorSystem(**SET, noise=0.0, rotate=False, scale_range=(1.0, 1.0))
    s = sys.make_samples(_loop_episode(), torch.Generator().manual_seed(0))
    assert s["history"].shape == (s["target"].shape[0], 3, 48, 48) and s["anchor"].shape[1:] == (N, N)
    torch.testing.assert_close(s["history"][:, -1], s["target"])
    assert float(s["target"].sum()) > 0
    noisy = CorrectorSystem(**SET, noise=0.15, rotate=False, scale_range=(1.0, 1.0))
    s2 = noisy.make_samples(_loop_episode(), torch.Generator().manual_seed(0))
    assert float((s2["history"][:, -1] - s2["target"]).abs().mean()) > 1e-3


def test_rotate_scale_is_a_rotation_about_the_centre():
    x = torch.rand(2, 12, 12)
    torch.testing.assert_close(rotate_scale(x, math.pi / 2, 1.0), torch.rot90(x, 1, dims=(-2, -1)))
    torch.testing.assert_close(rotate_scale(x, 0.0, 1.0), x)
    small = torch.zeros(1, 12, 12)
    small[0, 5:7, 5:7] = 1.0
    assert float(rotate_scale(small, 0.0, 2.0).sum()) == pytest.approx(16.0, abs=1e-4)  # 2x zoom, 4x area


def test_training_step_and_weights_only_checkpoint(tmp_path):
    sys = CorrectorSystem(**SET)
    ep = {k: v[0] for k, v in _loop_episode().items()}
    tr = trainer(tmp_path, max_epochs=2, limit_val_batches=1)
    tr.fit(sys, DataLoader([ep], batch_size=1), DataLoader([ep], batch_size=1))
    assert tr.global_step == 2
    assert {"val/loss", "val/loss_uncorrected"} <= set(tr.callback_metrics)
    path = tmp_path / "corr.ckpt"
    tr.save_checkpoint(path)
    again = CorrectorSystem.load_from_checkpoint(path, weights_only=True)
    assert all(torch.equal(a, b) for a, b in zip(again.parameters(), sys.parameters()))


def test_validation_logs_paper_map_metrics_of_corrected_and_uncorrected_maps(tmp_path):
    """Noise-free samples: the uncorrected map is the target (MSE 0, Cor 1); the corrected map's metrics are the
    paper metrics of the corrector's output on the same samples (validation batch 0's generator)."""
    from esm_lit.metrics import map_correlation, map_mse, map_mutual_information

    torch.manual_seed(0)
    sys = CorrectorSystem(**SET, noise=0.0, rotate=False, scale_range=(1.0, 1.0))
    ep = {k: v[0] for k, v in _loop_episode().items()}
    got = trainer(tmp_path).validate(sys, DataLoader([ep], batch_size=1), verbose=False)[0]
    assert got["val/map_mse_uncorrected"] == pytest.approx(0.0, abs=1e-12)
    assert got["val/map_cor_uncorrected"] == pytest.approx(1.0, abs=1e-9)
    s = sys.make_samples({k: v[None] for k, v in ep.items()}, torch.Generator().manual_seed(10_007))
    sys.eval()
    with torch.no_grad():
        pred = sys(s["anchor"], s["recalled"], s["history"])
    for key, fn in (("map_mse", map_mse), ("map_cor", map_correlation), ("map_mi", map_mutual_information)):
        assert got[f"val/{key}"] == pytest.approx(float(fn(pred, s["target"])), abs=1e-6), key
    assert got["val/map_count"] == s["target"].shape[0]
