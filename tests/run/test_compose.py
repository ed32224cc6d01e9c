"""Every experiment composes; data configs instantiate; schemas reject misspelt keys and wrong types by name."""
from __future__ import annotations

import dataclasses
import importlib
import inspect
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from esm_lit.config import SCHEMAS, conf_dir, experiments, register_schemas
from esm_lit.run.instantiate import datamodule_from

EVAL_EXPERIMENTS = {"fig5_mazes", "fig5_indoor", "fig6", "table1"}


def _compose(config_name, overrides):
    register_schemas()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose(config_name=config_name, overrides=overrides)


def test_all_expected_experiments_exist():
    assert {"pretrain_bvu", "train_bvu", "pretrain_pu", "pretrain_corrector", "finetune_esmn", "fig5_mazes",
            "fig5_indoor", "fig6", "table1", "quickstart"} <= set(experiments())


@pytest.mark.parametrize("name", experiments())
def test_experiment_composes_and_data_instantiates(name, run_dataset, tmp_path):
    config = "eval" if name in EVAL_EXPERIMENTS else "train"
    cfg = _compose(config, [f"experiment={name}", f"data.root={run_dataset}", f"paths.root_dir={tmp_path}",
                            "paths.output_dir=" + str(tmp_path / "out")])
    assert cfg.experiment_name == name
    assert cfg.model._target_.startswith("esm_lit.systems.")
    OmegaConf.to_container(cfg.data, resolve=True)
    OmegaConf.to_container(cfg.model, resolve=True)
    dm = datamodule_from(cfg)
    assert type(dm).__name__ in cfg.data._target_
    if name in EVAL_EXPERIMENTS:
        assert cfg.task == "test"


@pytest.mark.parametrize("override,key", [("data.widnow=3", "widnow"), ("model.lamda=0.3", "lamda"),
                                          ("paths.logdir=x", "logdir"), ("sed=1", "sed")])
def test_misspelt_override_fails_with_its_name(override, key):
    with pytest.raises((ConfigCompositionException, ConfigKeyError), match=key):
        _compose("train", ["experiment=train_bvu", override])


def test_misspelt_key_in_a_config_file_fails_with_its_name():
    """Without the schema a typo in a YAML file would merge silently; with it, composition names the key."""
    here = Path(__file__).resolve().parent
    with pytest.raises((ConfigCompositionException, ConfigKeyError), match="windw"):
        _compose("train", [f"hydra.searchpath=[file://{here / 'conf'}]", "experiment=typo_in_file"])


@pytest.mark.parametrize("override,key", [("data.window=abc", "window"), ("seed=abc", "seed"),
                                          ("model.lam=high", "lam")])
def test_wrong_type_fails_with_its_name(override, key):
    with pytest.raises((ConfigCompositionException, ValidationError), match=key):
        _compose("train", ["experiment=train_bvu", override])


@pytest.mark.parametrize("schema", [s for s in SCHEMAS["model"].values()], ids=lambda s: s.__name__)
def test_model_schema_fields_exist_on_the_system(schema):
    """Drift check against the systems' __init__ (every system exists: a target that does not import fails)."""
    module, _, cls_name = schema._target_.rpartition(".")
    cls = getattr(importlib.import_module(module), cls_name)
    params = inspect.signature(cls.__init__).parameters
    fields = [f.name for f in dataclasses.fields(schema) if not f.name.startswith("_")]
    assert [f for f in fields if f not in params] == []


def test_sub_network_keyword_dicts_are_settable_from_the_command_line():
    cfg = _compose("train", ["experiment=finetune_esmn", "model.corrector=register",
                             "+model.corrector_kwargs.fraction=0.5", "+model.pu_kwargs={width: 8}"])
    assert cfg.model.corrector_kwargs == {"fraction": 0.5} and cfg.model.pu_kwargs == {"width": 8}
    assert _compose("train", ["experiment=finetune_esmn"]).model.mapper_kwargs == {}
