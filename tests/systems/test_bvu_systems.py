"""BVU LightningModules: TBPTT optimizer steps, learning, strict checkpoint loading, weights_only checkpoints."""
from __future__ import annotations

import pytest
import torch

from esm_lit.systems.bvu import BVUPerFrameSystem, BVURecurrentSystem
from esm_lit.systems.checkpoints import load_prefixed

from ._batches import MICRO, TINY, loader, trainer


def micro_loader(**kw):
    """Windows of 16 px frames / 16-cell maps, matching ``MICRO``."""
    return loader(S=16, N=16, **kw)


@pytest.mark.parametrize("k,chunks", [(3, 3), (4, 2), (None, 1)])
def test_one_tbptt_batch_makes_one_optimizer_step_per_chunk(tmp_path, k, chunks):
    sys = BVURecurrentSystem(**MICRO, tbptt_k=k)
    before = [p.detach().clone() for p in sys.bvu.parameters()]
    tr = trainer(tmp_path, max_epochs=1, limit_train_batches=1, limit_val_batches=0)
    tr.fit(sys, train_dataloaders=micro_loader(n=4, T=8))
    assert tr.global_step == chunks
    assert any(not torch.equal(a, b) for a, b in zip(before, sys.bvu.parameters()))


def _eval_loss(sys, dl) -> float:
    sys.eval()
    with torch.no_grad():
        losses = [torch.nn.functional.mse_loss(sys(b["frames"].flatten(0, 1)), b["local_map"].flatten(0, 1))
                  for b in dl]
    sys.train()
    return float(torch.stack(losses).mean())


def test_short_per_frame_fit_lowers_the_loss(tmp_path):
    torch.manual_seed(0)
    dl = loader(n=8, T=4, batch_size=8)  # 32 px / 32 cells: the 16-cell maps are too coarse to learn in 40 epochs
    sys = BVUPerFrameSystem(**TINY)
    before = _eval_loss(sys, dl)
    trainer(tmp_path, max_epochs=40, limit_val_batches=0).fit(sys, train_dataloaders=dl)
    after = _eval_loss(sys, dl)
    assert after < 0.5 * before, (before, after)


def test_recurrent_fit_with_teacher_forcing_and_step_schedule(tmp_path):
    torch.manual_seed(0)
    sys = BVURecurrentSystem(**MICRO, tbptt_k=4, teacher_forcing=True, schedule="step", lr_step_size=2,
                             lr_gamma=0.5)
    tr = trainer(tmp_path, max_epochs=1, limit_train_batches=2, limit_val_batches=1)
    tr.fit(sys, train_dataloaders=micro_loader(n=8, T=8), val_dataloaders=micro_loader(n=4, T=8))
    assert tr.global_step == 4
    assert sys.optimizers().param_groups[0]["lr"] == pytest.approx(2e-3 * 0.25)
    assert {"train/loss", "val/loss", "val/mse", "val/corr"} <= set(tr.callback_metrics)


def _checkpoint(tmp_path, sys, name="ckpt.ckpt"):
    tr = trainer(tmp_path, max_epochs=1, limit_train_batches=1, limit_val_batches=0)
    tr.fit(sys, train_dataloaders=micro_loader(n=4, T=4))
    path = tmp_path / name
    tr.save_checkpoint(path)
    return path


def test_checkpoints_load_with_weights_only_and_init_the_recurrent_system(tmp_path):
    per_frame = BVUPerFrameSystem(**MICRO)
    path = _checkpoint(tmp_path, per_frame)
    ckpt = torch.load(path, weights_only=True)
    assert ckpt["hyper_parameters"]["mapper"] == "small"
    again = BVUPerFrameSystem.load_from_checkpoint(path, weights_only=True)
    for a, b in zip(again.parameters(), per_frame.parameters()):
        assert torch.equal(a, b)
    rec = BVURecurrentSystem(**MICRO, init_from=str(path))
    for (ka, a), (kb, b) in zip(rec.bvu.mapper.state_dict().items(), per_frame.bvu.mapper.state_dict().items()):
        assert ka == kb and torch.equal(a, b)
    rec_path = _checkpoint(tmp_path, rec, "rec.ckpt")
    assert torch.load(rec_path, weights_only=True)["hyper_parameters"]["init_from"] == str(path)


def test_strict_loading_names_missing_and_unexpected_keys(tmp_path):
    path = _checkpoint(tmp_path, BVUPerFrameSystem(**MICRO))
    ckpt = torch.load(path, weights_only=True)
    gone = next(k for k in ckpt["state_dict"] if k.startswith("bvu.mapper."))
    del ckpt["state_dict"][gone]
    ckpt["state_dict"]["bvu.mapper.extra.weight"] = torch.zeros(1)
    bad = tmp_path / "bad.ckpt"
    torch.save(ckpt, bad)
    with pytest.raises(KeyError) as e:
        BVURecurrentSystem(**MICRO, init_from=str(bad))
    assert gone in str(e.value) and "bvu.mapper.extra.weight" in str(e.value) and "bad.ckpt" in str(e.value)
    other = BVURecurrentSystem(**{**MICRO, "mapper_kwargs": {"width": 8, "hidden": 16}})
    with pytest.raises(KeyError, match="shape"):
        load_prefixed(other.bvu.mapper, path, "bvu.mapper.")
    with pytest.raises(KeyError, match="no state-dict keys start with 'pu.'"):
        load_prefixed(other.bvu.mapper, path, "pu.")


def test_bad_settings_name_the_key():
    with pytest.raises(ValueError, match="mapper='nope'"):
        BVUPerFrameSystem(mapper="nope")
    with pytest.raises(ValueError, match="schedule='cosine'"):
        BVURecurrentSystem(**MICRO, schedule="cosine")
