"""Table I baselines: LSTM Direct / 3D-CNN systems learn, checkpoints load weights_only, capacity is enforced."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from esm_lit.geometry import integrate
from esm_lit.systems.global_baselines import (CNN3DDirectSystem, LSTMDirectSystem, capacity_steps,
                                              subsample_frames)
from esm_lit.runtime.targets import world_windows

from ._batches import fit_train_only, trainer

LSTM = dict(mapper="small", image_size=16, map_size=16, mapper_kwargs={"width": 4, "hidden": 16}, hidden=16,
            out_size=8, global_extent=4.0, tbptt_k=8, lr=3e-3)
CNN3D = dict(n_frames=4, frame_every=3, image_size=16, width=4, hidden=16, out_size=8, global_extent=4.0,
             samples_per_update=4, updates_per_episode=2, eval_points=3, lr=3e-3)


def _episode(T: int = 12, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    delta = np.stack([rng.uniform(0, 0.2, T), np.zeros(T), rng.uniform(-0.2, 0.2, T)], 1)
    delta[0] = 0
    pose = integrate(delta, start=(1.0, -1.0, 0.3))
    world = (rng.random((40, 40)) > 0.5).astype(np.float32)
    return {"frames": torch.rand(1, T, 3, 16, 16) * 2 - 1, "pose": torch.tensor(pose[None], dtype=torch.float32),
            "global_free": torch.from_numpy(world)[None], "global_origin": torch.tensor([[-1.0, 3.0]]).double(),
            "global_cell": torch.tensor([0.1]).double()}


def test_subsampling_keeps_every_kth_frame_pads_with_zeros_and_refuses_beyond_capacity():
    frames = torch.arange(10.0).reshape(1, 10, 1, 1, 1).expand(1, 10, 3, 2, 2)
    assert capacity_steps(4, 3) == 10
    x = subsample_frames(frames, 5, 4, 3)  # frames 0 and 3, then 2 zero frames
    assert x.shape == (1, 4, 3, 2, 2)
    assert x[0, :, 0, 0, 0].tolist() == [0.0, 3.0, 0.0, 0.0]
    assert subsample_frames(frames, 10, 4, 3)[0, :, 0, 0, 0].tolist() == [0.0, 3.0, 6.0, 9.0]
    long = torch.zeros(1, 11, 3, 2, 2)
    with pytest.raises(ValueError, match="capacity"):
        subsample_frames(long, 11, 4, 3)


def test_shapes_and_targets_are_the_gt_windows_at_the_true_pose():
    b = _episode()
    lstm = LSTMDirectSystem(**LSTM)
    with torch.no_grad():
        maps, (h, c) = lstm(b["frames"])
    assert maps.shape == (1, 12, 8, 8) and h.shape == (1, 1, 16)
    assert maps.min().item() >= 0 and maps.max().item() <= 1
    want = world_windows(b["global_free"][0], b["pose"][0], b["global_origin"][0], 0.1, 8, 0.5)
    assert torch.allclose(lstm._targets(b, b["pose"][0]), want)
    cnn = CNN3DDirectSystem(**CNN3D)
    assert cnn.capacity == 10
    assert cnn.predict_at(b["frames"], 7).shape == (1, 8, 8)
    with pytest.raises(ValueError, match=r"t=11 > model's capacity"):
        cnn.predict_at(b["frames"], 11)


@pytest.mark.parametrize("cls,kw", [(LSTMDirectSystem, LSTM), (CNN3DDirectSystem, CNN3D)],
                         ids=["lstm_direct", "cnn3d_direct"])
def test_training_lowers_the_loss_and_the_checkpoint_loads_weights_only(tmp_path, cls, kw):
    torch.manual_seed(0)
    b = {k: v[0] for k, v in _episode().items()}
    dl = DataLoader([b], batch_size=1)
    sys = cls(**kw)
    val = trainer(tmp_path)
    before = float(val.validate(sys, dl, verbose=False)[0]["val/loss"])
    tr = trainer(tmp_path, max_epochs=15, limit_val_batches=0)
    fit_train_only(tr, sys, dl)
    after = float(val.validate(sys, dl, verbose=False)[0]["val/loss"])
    assert after < 0.8 * before, (before, after)
    path = tmp_path / "m.ckpt"
    tr.save_checkpoint(path)
    ck = torch.load(path, map_location="cpu", weights_only=True)
    again = cls(**ck["hyper_parameters"])
    again.load_state_dict(ck["state_dict"])
    for (k, v), w in zip(again.state_dict().items(), sys.state_dict().values()):
        assert torch.equal(v, w), k


def test_lstm_direct_encoder_initialises_from_a_bvu_checkpoint(tmp_path):
    from esm_lit.systems.bvu import BVUPerFrameSystem

    bvu = BVUPerFrameSystem(mapper="small", image_size=16, map_size=16, map_extent=3.84,
                            mapper_kwargs={"width": 4, "hidden": 16})
    path = tmp_path / "bvu.ckpt"
    torch.save({"state_dict": {f"bvu.{k}": v for k, v in bvu.bvu.state_dict().items()},
                "hyper_parameters": dict(bvu.hparams)}, path)
    sys = LSTMDirectSystem(**LSTM, bvu_ckpt=str(path))
    for k, v in bvu.bvu.mapper.encoder.state_dict().items():
        assert torch.equal(sys.net.encoder.state_dict()[k], v), k
    with pytest.raises(ValueError, match="mapper='biclassi'"):
        LSTMDirectSystem(**{**LSTM, "mapper": "biclassi"})
