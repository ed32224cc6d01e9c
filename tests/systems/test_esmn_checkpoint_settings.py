"""Settings follow the checkpoint: an ESMN (and LSTM Direct) built on real tiny BVU / PU / corrector checkpoints
takes the architecture they were trained with; an explicit setting that disagrees fails naming the key."""
from __future__ import annotations

import pytest
import torch

from esm_lit.systems.bvu import BVUPerFrameSystem
from esm_lit.systems.corrector import CorrectorSystem
from esm_lit.systems.esmn import ESMNSystem
from esm_lit.systems.global_baselines import LSTMDirectSystem
from esm_lit.systems.pu import PlaceUnitSystem

from ._batches import fit_train_only, loader, trainer

BVU_KW = dict(mapper="small", image_size=32, map_size=32, map_extent=7.68, mapper_kwargs={"width": 8, "hidden": 32})


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory):
    """A BVU trained one step with the defaults (gated merge), a tanh BVU, a PU and a corrector checkpoint."""
    d = tmp_path_factory.mktemp("ckpts")
    out = {}
    torch.manual_seed(0)
    gated = BVUPerFrameSystem(**BVU_KW)  # merge left at its default
    tr = trainer(d, max_epochs=1, limit_train_batches=1, limit_val_batches=0)
    fit_train_only(tr, gated, loader(n=4, T=2))
    out["bvu"] = d / "bvu.ckpt"
    tr.save_checkpoint(out["bvu"])
    out["bvu_module"] = gated
    tanh = BVUPerFrameSystem(**BVU_KW, merge="tanh", lam=0.5)
    out["bvu_tanh"] = d / "bvu_tanh.ckpt"
    torch.save({"state_dict": tanh.state_dict(), "hyper_parameters": dict(tanh.hparams)}, out["bvu_tanh"])
    pu = PlaceUnitSystem(place_net="small", image_size=32, dim=16, distance="l1",
                         net_kwargs={"width": 8, "hidden": 32}, figures=False)
    out["pu"] = d / "pu.ckpt"
    torch.save({"state_dict": pu.state_dict(), "hyper_parameters": dict(pu.hparams)}, out["pu"])
    out["pu_module"] = pu
    cor = CorrectorSystem(width=4, depth=2, map_size=32, map_extent=7.68, global_size=48)
    out["corrector"] = d / "corrector.ckpt"
    torch.save({"state_dict": cor.state_dict(), "hyper_parameters": dict(cor.hparams)}, out["corrector"])
    out["corrector_module"] = cor
    return out


def test_the_esmn_takes_the_architecture_of_its_checkpoints(ckpts):
    sys = ESMNSystem(bvu_ckpt=str(ckpts["bvu"]), pu_ckpt=str(ckpts["pu"]), corrector_ckpt=str(ckpts["corrector"]),
                     memory_size=48)
    h = sys.hparams
    assert (h.merge, h.mapper, h.image_size, h.mapper_kwargs) == ("gated", "small", 32, {"width": 8, "hidden": 32})
    assert (h.place_net, h.pu_dim, h.distance, h.pu_kwargs) == ("small", 16, "l1", {"width": 8, "hidden": 32})
    assert h.corrector == "3dcnn" and h.corrector_kwargs == {"width": 4, "depth": 2}
    for part, ref in (("bvu", ckpts["bvu_module"].bvu), ("place_net", ckpts["pu_module"].net),
                      ("corrector", ckpts["corrector_module"].corrector)):
        for k, v in ref.state_dict().items():
            assert torch.equal(getattr(sys, part).state_dict()[k], v), f"{part}.{k}"
    assert sys.core.memory.map_channels == 2  # the gated merge's belief + confidence


def test_an_explicit_setting_that_disagrees_names_the_key(ckpts):
    with pytest.raises(ValueError, match=r"model\.merge='tanh' but .*bvu\.ckpt was trained with merge='gated'"):
        ESMNSystem(bvu_ckpt=str(ckpts["bvu"]), merge="tanh")
    with pytest.raises(ValueError, match=r"model\.map_size=16 but .*bvu\.ckpt was trained with map_size=32"):
        ESMNSystem(bvu_ckpt=str(ckpts["bvu"]), map_size=16)
    with pytest.raises(ValueError, match=r"model\.distance='mse' but .*pu\.ckpt was trained with distance='l1'"):
        ESMNSystem(bvu_ckpt=str(ckpts["bvu"]), pu_ckpt=str(ckpts["pu"]), distance="mse")
    with pytest.raises(ValueError, match=r"model\.corrector='register' but .*corrector\.ckpt"):
        ESMNSystem(bvu_ckpt=str(ckpts["bvu"]), corrector_ckpt=str(ckpts["corrector"]), corrector="register")
    # agreeing explicit values are fine
    assert ESMNSystem(bvu_ckpt=str(ckpts["bvu"]), merge="gated", image_size=32).hparams.merge == "gated"


def test_parts_of_different_image_sizes_name_both_files(ckpts, tmp_path):
    pu = PlaceUnitSystem(place_net="small", image_size=64, dim=16, net_kwargs={"width": 8, "hidden": 32},
                         figures=False)
    path = tmp_path / "pu64.ckpt"
    torch.save({"state_dict": pu.state_dict(), "hyper_parameters": dict(pu.hparams)}, path)
    with pytest.raises(ValueError, match=r"model\.image_size: .*bvu\.ckpt was trained with image_size=32, "
                                         r".*pu64\.ckpt with image_size=64"):
        ESMNSystem(bvu_ckpt=str(ckpts["bvu"]), pu_ckpt=str(path))


def test_lam_is_a_setting_of_the_merge_not_a_weight(ckpts):
    follows = ESMNSystem(bvu_ckpt=str(ckpts["bvu_tanh"]), place_net="none")
    assert follows.hparams.lam == 0.5 and float(follows.bvu.merge.lam) == pytest.approx(0.5)
    swept = ESMNSystem(bvu_ckpt=str(ckpts["bvu_tanh"]), place_net="none", lam=0.8)
    assert float(swept.bvu.merge.lam) == pytest.approx(0.8)  # not the checkpoint's buffer
    for k, v in follows.bvu.mapper.state_dict().items():
        assert torch.equal(swept.bvu.mapper.state_dict()[k], v), k


def test_an_esmn_checkpoint_records_the_resolved_settings(ckpts, tmp_path):
    from esm_lit.streaming import ESMNStream

    sys = ESMNSystem(bvu_ckpt=str(ckpts["bvu"]), pu_ckpt=str(ckpts["pu"]), memory_size=48, write_window=16)
    path = tmp_path / "esmn.ckpt"
    torch.save({"state_dict": sys.state_dict(), "hyper_parameters": dict(sys.hparams)}, path)
    stream = ESMNStream.from_checkpoint(path)
    assert stream.settings["merge"] == "gated" and stream.settings["write_window"] == 16


def test_lstm_direct_follows_its_bvu_checkpoint(ckpts):
    sys = LSTMDirectSystem(bvu_ckpt=str(ckpts["bvu"]), hidden=16, out_size=8)
    assert (sys.hparams.image_size, sys.hparams.map_size, sys.hparams.mapper_kwargs) == (32, 32,
                                                                                         {"width": 8, "hidden": 32})
    with pytest.raises(ValueError, match=r"model\.image_size=64 but .*bvu\.ckpt was trained with image_size=32"):
        LSTMDirectSystem(bvu_ckpt=str(ckpts["bvu"]), image_size=64)


def test_finetune_esmn_composes_and_builds_on_a_default_bvu_with_no_extra_overrides(tmp_path):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from esm_lit.config import conf_dir, register_schemas
    from esm_lit.run.instantiate import checked_instantiate

    bvu = BVUPerFrameSystem()  # every setting at its default: the gated merge's mapper
    path = tmp_path / "bvu_defaults.ckpt"
    torch.save({"state_dict": bvu.state_dict(), "hyper_parameters": dict(bvu.hparams)}, path)
    register_schemas()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["experiment=finetune_esmn", f"model.bvu_ckpt={path}"])
    GlobalHydra.instance().clear()
    sys = checked_instantiate(cfg.model, "model")
    assert sys.hparams.merge == "gated" and sys.hparams.mapper == "small"
    assert cfg.optimized_metric == "val/global_map_cor" and cfg.optimized_mode == "max"
