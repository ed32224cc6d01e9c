"""Each component's settings are defined once (esm_lit.settings): the Hydra schemas, the systems' keywords and saved
hyperparameters, the runtime defaults and the checkpoint key maps are all derived from the definitions, so a new
setting touches its definition and its use only. Oracles: the definitions' own fields and defaults (dataclasses),
read independently of the derived objects."""
from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass
from typing import Optional

import pytest
from omegaconf import OmegaConf

from esm_lit.checkpoints import weights
from esm_lit.checkpoints.modules import BVU_KEYS
from esm_lit.config import schema
from esm_lit.models.bvu_factory import build_bvu
from esm_lit.runtime.corrections import CORRECTIONS
from esm_lit.runtime.parts import ESMN_DEFAULTS
from esm_lit.settings import (AUTHORS_RADIUS_M, CORRECTION_NAMES, BVUPerFrameSettings, BVURecurrentSettings,
                              BVUSettings, CorrectorSystemSettings, ESMNSettings, LoopClosureSettings,
                              PlaceUnitSettings, PlaceUnitSystemSettings, UnknownSetting)
from esm_lit.settings._base import Settings, compose, setting
from esm_lit.systems.bvu import BVUPerFrameSystem, BVURecurrentSystem
from esm_lit.systems.corrector import CorrectorSystem
from esm_lit.systems.esmn import ESMNSystem
from esm_lit.systems.pu import PlaceUnitSystem

ESMN_UNSET = {"mapper", "merge", "lam", "image_size", "map_size", "map_extent", "state_upsample", "mapper_kwargs",
              "merge_kwargs", "place_net", "pu_dim", "pu_kwargs", "distance", "corrector", "corrector_kwargs"}
#: (schema, definition, system, keys the schema leaves None)
DERIVED = [(schema.BVUPerFrameConfig, BVUPerFrameSettings, BVUPerFrameSystem, set()),
           (schema.BVURecurrentConfig, BVURecurrentSettings, BVURecurrentSystem,
            {"mapper", "merge", "map_size", "map_extent", "state_upsample", "mapper_kwargs", "merge_kwargs"}),
           (schema.PlaceUnitConfig, PlaceUnitSystemSettings, PlaceUnitSystem, set()),
           (schema.CorrectorConfig, CorrectorSystemSettings, CorrectorSystem, set()),
           (schema.ESMNConfig, ESMNSettings, ESMNSystem, ESMN_UNSET)]


def _own_defaults(cls) -> dict:
    """The definition's defaults read from its dataclass fields (the oracle)."""
    out = {}
    for f in dataclasses.fields(cls):
        out[f.name] = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
    return out


@pytest.mark.parametrize("node, definition, system, unset", DERIVED, ids=lambda x: getattr(x, "__name__", ""))
def test_schema_and_system_keywords_are_the_definition(node, definition, system, unset):
    names = [f.name for f in dataclasses.fields(node) if f.name != "_target_"]
    assert names == [f.name for f in dataclasses.fields(definition)]
    cfg = OmegaConf.to_container(OmegaConf.structured(node))
    for key, default in _own_defaults(definition).items():
        if isinstance(default, dict) or (default is None and "kwargs" in key):
            assert cfg[key] == {}, key  # settable from the command line: model.<key>.width=8
        elif key in unset:
            assert cfg[key] is None, key
        else:
            assert cfg[key] == (list(default) if isinstance(default, tuple) else default), key
    params = inspect.signature(system.__init__).parameters
    assert [p for p in params if p != "self"] == names
    assert {k for k in names if params[k].default is None and _own_defaults(definition)[k] is not None} == \
        {k for k in unset if _own_defaults(definition)[k] is not None}


def test_the_esmn_saves_the_definition_as_plain_hyperparameters():
    sys = ESMNSystem(mapper="small", image_size=32, mapper_kwargs={"width": 8, "hidden": 32}, place_net="none")
    h = dict(sys.hparams)
    assert list(h) == list(ESMNSettings.keys())
    defaults = _own_defaults(ESMNSettings)
    assert {k: h[k] for k in h if k not in ESMN_UNSET} == {k: defaults[k] for k in h if k not in ESMN_UNSET}
    assert h["merge"] == "gated" and h["lam"] == 0.5  # the definition's merge; lam: the merge's default

    def plain(v):
        return v is None or isinstance(v, (bool, int, float, str)) or \
            (isinstance(v, (list, tuple)) and all(map(plain, v))) or \
            (isinstance(v, dict) and all(isinstance(k, str) and plain(x) for k, x in v.items()))
    assert all(plain(v) for v in h.values())


def test_runtime_defaults_and_checkpoint_key_maps_come_from_the_definitions():
    runtime = ("bvu", "place_unit", "memory", "loop_closure", "correction")
    keys = [flat for g in runtime for flat in ESMNSettings.GROUPS[g][1].values()]
    defaults = _own_defaults(ESMNSettings)
    assert ESMN_DEFAULTS == {k: defaults[k] for k in dict.fromkeys(keys)}
    assert BVU_KEYS == tuple(f.name for f in dataclasses.fields(BVUSettings))
    assert set(weights.BVU_ARCH) == {f.name for f in dataclasses.fields(BVUSettings)} - {"lam"}
    assert weights.PU_ARCH == {"place_net": "place_net", "image_size": "image_size", "pu_dim": "dim",
                               "distance": "distance", "pu_kwargs": "net_kwargs"}
    assert set(weights.PU_ARCH.values()) == {f.name for f in dataclasses.fields(PlaceUnitSettings)}
    assert set(weights.CORRECTOR_ARCH.values()) <= set(CorrectorSystemSettings.keys())
    assert set(weights.CORRECTOR_ARCH) <= set(ESMNSettings.keys())
    assert ESMNSystem.EVAL_SETTINGS == {"memory_size", "loop_closure", "radius_m", "recent_window", "alpha",
                                        "sequence_length", "sequence_step_m", "sequence_turn_m", "history",
                                        "history_every", "correct_size", "correct_gap", "egomotion", "write_window",
                                        "label_radius_m", "place_cap"}
    assert tuple(CORRECTIONS) == CORRECTION_NAMES


def test_one_merge_default_and_one_authors_radius():
    assert _own_defaults(BVUSettings)["merge"] == "gated"
    assert ESMN_DEFAULTS["merge"] == "gated" and BVURecurrentSystem.ARCH_DEFAULTS["merge"] == "gated"
    assert OmegaConf.structured(schema.BVUPerFrameConfig).merge == "gated"
    assert isinstance(build_bvu().merge, type(build_bvu(merge="gated").merge))
    assert AUTHORS_RADIUS_M == 10 ** 0.5
    for default in (_own_defaults(LoopClosureSettings)["radius_m"], ESMN_DEFAULTS["radius_m"],
                    OmegaConf.structured(schema.ESMNConfig).radius_m, CorrectorSystemSettings.defaults()["radius_m"]):
        assert default == AUTHORS_RADIUS_M


def test_a_new_setting_needs_only_its_definition():
    """A component with one more field: the composed definition, its schema and a system's keywords have it."""

    @dataclass
    class Extra(Settings):
        new_gate_m: float = setting(2.5, at_eval=True)
        new_mode: Optional[str] = setting(None, follows=True)

    composed = compose("WithExtra", {"bvu": BVUSettings, "extra": Extra}, module=__name__)
    node = schema.settings_schema("WithExtraConfig", composed, "x.Y", unset=composed.follow_keys())
    cfg = OmegaConf.structured(node)
    assert cfg.new_gate_m == 2.5 and cfg.new_mode is None and "new_gate_m" in composed.eval_keys()
    assert composed.from_dict({"new_gate_m": 1.0}).part("extra") == Extra(new_gate_m=1.0)


def test_bad_values_name_the_model_key():
    with pytest.raises(UnknownSetting, match=r"model\.radius"):
        ESMNSettings.from_dict({"radius": 2.0})
    with pytest.raises(TypeError, match=r"model\.pu_dims"):  # as an unknown keyword argument
        ESMNSystem(pu_dims=8)
    with pytest.raises(ValueError, match=r"model\.recent_window='80': expected int"):
        ESMNSettings.from_dict({"recent_window": "80"})
    with pytest.raises(ValueError, match=r"model\.betas=\[0\.5\]: expected 2 values"):
        ESMNSettings.from_dict({"betas": [0.5]})
    with pytest.raises(ValueError, match=r"model\.corrector='cnn'"):
        ESMNSettings.from_dict({"corrector": "cnn"})
    with pytest.raises(ValueError, match=r"model\.map_size=0"):
        BVUSettings.from_dict({"map_size": 0})
    ok = ESMNSettings.from_dict({"radius_m": 2, "mapper": None}, unset=True)  # an int is a float; None = unset
    assert ok.radius_m == 2 and ok.mapper is None
    with pytest.raises(ValueError, match=r"model\.mapper=None"):
        ESMNSettings.from_dict({"mapper": None})


def test_composition_refuses_a_shared_key_that_disagrees():
    @dataclass
    class Other(Settings):
        image_size: int = setting(32)

    with pytest.raises(ValueError, match="image_size"):
        compose("Clash", {"bvu": BVUSettings, "other": Other}, module=__name__)
    with pytest.raises(ValueError, match="nope"):
        compose("Bad", {"bvu": BVUSettings}, module=__name__, defaults={"nope": 1})
