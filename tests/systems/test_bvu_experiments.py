"""The BVU experiments' configs: Figure 5 tests what train_bvu trains; the lambda searches optimise val/map_cor."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import OmegaConf

from esm_lit.config import conf_dir, register_schemas

#: the BVU settings that shape its weights (a checkpoint loads only into the same)
ARCH = ("mapper", "merge", "image_size", "map_size", "map_extent", "state_upsample", "mapper_kwargs", "merge_kwargs")


def _compose(config_name, overrides):
    register_schemas()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=overrides)
    return OmegaConf.to_container(cfg.model, resolve=True), OmegaConf.to_container(cfg.data, resolve=True)


@pytest.mark.parametrize("fig5,data", [("fig5_mazes", "maze"), ("fig5_indoor", "indoor")])
def test_fig5_experiments_build_the_model_train_bvu_trains(fig5, data, tmp_path):
    paths = [f"paths.root_dir={tmp_path}", f"paths.output_dir={tmp_path / 'out'}"]
    trained, tdata = _compose("train", ["experiment=train_bvu", f"data={data}", *paths])
    tested, edata = _compose("eval", [f"experiment={fig5}", *paths])
    assert tested["_target_"] == trained["_target_"] == "esm_lit.systems.bvu.BVURecurrentSystem"
    assert {k: tested[k] for k in ARCH} == {k: trained[k] for k in ARCH}
    assert tested["lam"] == trained["lam"]
    # the windows of evaluation/fig5.py: 32 steps, true egomotion, frames of the model's image size
    assert (edata["window"], edata["egomotion"], edata["image_size"]) == (32, "true", tested["image_size"])
    assert edata["root"] == tdata["root"]


def test_lambda_searches_maximise_the_validation_map_correlation(tmp_path):
    optuna = yaml.safe_load(open(Path(conf_dir()) / "hparams_search" / "bvu_lambda_optuna.yaml"))
    assert (optuna["optimized_metric"], optuna["optimized_mode"]) == ("val/map_cor", "max")
    assert optuna["hydra"]["sweeper"]["direction"] == "maximize"
    assert "model.lam" in optuna["hydra"]["sweeper"]["params"]
    wandb = yaml.safe_load(open(Path(__file__).resolve().parents[2] / "sweeps" / "bvu_lambda.yaml"))
    assert wandb["metric"] == {"name": "val/map_cor", "goal": "maximize"} and "model.lam" in wandb["parameters"]
    train = yaml.safe_load(open(Path(conf_dir()) / "experiment" / "train_bvu.yaml"))
    assert (train["optimized_metric"], train["optimized_mode"]) == ("val/map_cor", "max")
