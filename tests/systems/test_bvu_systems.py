"""BVU LightningModules: TBPTT optimizer steps, learning, strict checkpoint loading, weights_only checkpoints."""
from __future__ import annotations

import pytest
import torch

from esm_lit.systems.bvu import BVUPerFrameSystem, BVURecurrentSystem
from esm_lit.checkpoints.weights import load_prefixed

from ._batches import MICRO, TINY, fit_train_only, loader, trainer


def micro_loader(**kw):
    """Windows of 16 px frames / 16-cell maps, matching ``MICRO``."""
    return loader(S=16, N=16, **kw)


@pytest.mark.parametrize("k,chunks", [(3, 3), (4, 2), (None, 1)])
def test_one_tbptt_batch_makes_one_optimizer_step_per_chunk(tmp_path, k, chunks):
    sys = BVURecurrentSystem(**MICRO, tbptt_k=k)
    before = [p.detach().clone() for p in sys.bvu.parameters()]
    tr = trainer(tmp_path, max_epochs=1, limit_train_batches=1, limit_val_batches=0)
    fit_train_only(tr, sys, micro_loader(n=4, T=8))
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
    fit_train_only(trainer(tmp_path, max_epochs=40, limit_val_batches=0), sys, dl)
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
    assert {"train/loss", "val/loss", "val/cell_mse_raw", "val/cell_corr_raw", "val/map_mse", "val/map_cor",
            "val/map_mi", "val/map_count"} <= set(tr.callback_metrics)
    assert "val/mse" not in tr.callback_metrics and "val/corr" not in tr.callback_metrics


def _checkpoint(tmp_path, sys, name="ckpt.ckpt"):
    tr = trainer(tmp_path, max_epochs=1, limit_train_batches=1, limit_val_batches=0)
    fit_train_only(tr, sys, micro_loader(n=4, T=4))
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


def _validate(sys, dl, tmp_path) -> dict[str, float]:
    tr = trainer(tmp_path)
    return tr.validate(sys, dataloaders=dl, verbose=False)[0]


def test_lambda_of_the_gated_merge_changes_the_validation_map_metrics(tmp_path):
    """Same weights, two lambdas: different val/map_* (the lambda sweep's objective sees lambda)."""
    dl = micro_loader(n=4, T=6, batch_size=2)
    torch.manual_seed(0)
    lo = BVURecurrentSystem(**MICRO, lam=0.1)
    hi = BVURecurrentSystem(**MICRO, lam=0.9)
    hi.bvu.mapper.load_state_dict(lo.bvu.mapper.state_dict())
    a, b = _validate(lo, dl, tmp_path), _validate(hi, dl, tmp_path)
    assert abs(a["val/map_cor"] - b["val/map_cor"]) > 1e-3 and abs(a["val/map_mse"] - b["val/map_mse"]) > 1e-4
    assert lo.hparams.lam == 0.1 and float(lo.bvu.merge.lam) == pytest.approx(0.1)


def test_validation_map_metrics_are_the_paper_metrics_of_the_final_step_map(tmp_path):
    """val/map_* = MapMSE / MapCorrelation / MapMutualInformation of beliefs[:, -1] vs accum_map[:, -1], averaged
    over every window (uneven batches: 5 windows in batches of 2)."""
    from esm_lit.metrics import map_correlation, map_mse, map_mutual_information

    torch.manual_seed(0)
    sys = BVURecurrentSystem(**MICRO, lam=0.3)
    dl = micro_loader(n=5, T=6, batch_size=2)
    got = _validate(sys, dl, tmp_path)
    sys.eval()
    with torch.no_grad():
        final = torch.cat([sys(b["frames"], b["delta"])[0][:, -1] for b in dl])
    gt = torch.cat([b["accum_map"][:, -1] for b in dl])
    assert got["val/map_count"] == 5
    for key, fn in (("map_mse", map_mse), ("map_cor", map_correlation), ("map_mi", map_mutual_information)):
        assert got[f"val/{key}"] == pytest.approx(float(fn(final, gt)), abs=1e-6), key


def test_per_frame_validation_map_metrics_score_the_per_frame_map(tmp_path):
    from esm_lit.metrics import map_mse

    torch.manual_seed(0)
    sys = BVUPerFrameSystem(**MICRO)
    dl = micro_loader(n=4, T=1, batch_size=2)
    got = _validate(sys, dl, tmp_path)
    sys.eval()
    with torch.no_grad():
        pred = torch.cat([sys(b["frames"][:, 0]) for b in dl])
    gt = torch.cat([b["local_map"][:, 0] for b in dl])
    assert got["val/map_mse"] == pytest.approx(float(map_mse(pred, gt)), abs=1e-6)
    assert {"val/cell_mse_raw", "val/cell_corr_raw", "val/map_cor", "val/map_mi"} <= set(got)


def test_lambda_with_a_merge_that_has_none_fails_naming_the_key():
    with pytest.raises(ValueError, match=r"model\.lam: merge='clamp' does not use lam"):
        BVURecurrentSystem(**{**MICRO, "merge": "clamp"}, lam=0.5)
    with pytest.raises(ValueError, match=r"model\.merge_kwargs\.lam: merge='clamp'"):
        BVUPerFrameSystem(**{**MICRO, "merge": "clamp", "merge_kwargs": {"lam": 0.3}})
    with pytest.raises(ValueError, match=r"model\.lam=0\.5 and model\.merge_kwargs\.lam=0\.3 disagree"):
        BVURecurrentSystem(**{**MICRO, "merge_kwargs": {"lam": 0.3}}, lam=0.5)
    with pytest.raises(ValueError, match=r"model\.lam=1\.5 must lie in \(0, 1\)"):
        BVURecurrentSystem(**MICRO, lam=1.5)
    clamp = BVURecurrentSystem(**{**MICRO, "merge": "clamp"})  # lam unset: fine
    assert clamp.hparams.lam is None
    assert BVURecurrentSystem(**MICRO).hparams.lam == 0.5  # the merge's default, recorded


def test_gated_lambda_travels_with_the_checkpoint(tmp_path):
    from esm_lit.checkpoints import bvu_from_checkpoint

    path = _checkpoint(tmp_path, BVURecurrentSystem(**MICRO, lam=0.8))
    assert torch.load(path, weights_only=True)["hyper_parameters"]["lam"] == 0.8
    assert float(bvu_from_checkpoint(path).merge.lam) == pytest.approx(0.8)


@pytest.mark.slow
def test_validation_map_metrics_reduce_across_two_ddp_ranks(tmp_path):
    """2 gloo ranks with 2 windows each log the same val/map_* as one process over all 4 windows (not rank 0's)."""
    torch.manual_seed(0)
    sys = BVURecurrentSystem(**MICRO, lam=0.3)
    dl = micro_loader(n=4, T=4, batch_size=1)
    one = _validate(sys, dl, tmp_path)
    two = trainer(tmp_path, strategy="ddp_spawn", devices=2).validate(sys, dataloaders=dl, verbose=False)[0]
    for key in ("val/map_mse", "val/map_cor", "val/map_mi", "val/loss", "val/cell_mse_raw"):
        assert two[key] == pytest.approx(one[key], abs=1e-6), key
    assert two["val/map_count"] == 4


def test_gated_checkpoint_from_before_lambda_loads_as_lambda_one_half(tmp_path):
    sys = BVURecurrentSystem(**MICRO)
    path = _checkpoint(tmp_path, sys)
    ckpt = torch.load(path, weights_only=True)
    del ckpt["state_dict"]["bvu.merge.lam_logit"]
    old = tmp_path / "old.ckpt"
    torch.save(ckpt, old)
    again = BVURecurrentSystem.load_from_checkpoint(old, weights_only=True)
    assert float(again.bvu.merge.lam) == 0.5


def test_the_recurrent_system_takes_its_architecture_from_init_from(tmp_path):
    """train_bvu built on a pretrained BVU needs no repeated settings; a contradicting one is named."""
    per_frame = BVUPerFrameSystem(**MICRO)
    path = _checkpoint(tmp_path, per_frame)
    rec = BVURecurrentSystem(image_size=MICRO["image_size"], init_from=str(path))
    for k in ("mapper", "merge", "map_size", "map_extent", "mapper_kwargs"):
        assert rec.hparams[k] == MICRO[k], k
    for (ka, a), (kb, b) in zip(rec.bvu.mapper.state_dict().items(), per_frame.bvu.mapper.state_dict().items()):
        assert ka == kb and torch.equal(a, b)
    with pytest.raises(ValueError, match=r"model\.merge='tanh' but .*ckpt\.ckpt was trained with merge='gated'"):
        BVURecurrentSystem(image_size=MICRO["image_size"], merge="tanh", init_from=str(path))
    with pytest.raises(ValueError, match=r"model\.image_size=32 but .* image_size=16 \(set data\.image_size=16\)"):
        BVURecurrentSystem(image_size=32, init_from=str(path))
    # without a checkpoint: the built-in architecture, recorded in the hyperparameters
    plain = BVURecurrentSystem(image_size=16)
    assert plain.hparams["mapper"] == "paper" and plain.hparams["merge"] == "gated" and plain.hparams["map_size"] == 32
