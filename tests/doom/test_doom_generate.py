"""``esm-lit generate dataset=vizdoom`` on one freedoom2 level: an esm_lit dataset with previews, the fixed split,
the engine's poses and egomotion within the paper's limits, the simulator's noise model; and the DataModules of
every stage (per-frame and recurrent windows, triplets, long episodes) read it."""
from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from data_modules.episode_windows import EpisodeWindowDataModule
from data_modules.long_episodes import LongEpisodeDataModule
from data_modules.triplets import TripletDataModule
from esm_lit import geometry as geo
from esm_lit.config import conf_dir, register_schemas
from esm_lit.episodes import episode_dirs, read_episode, read_manifest
from esm_lit.generation.cli import main

LEVELS = "[freedoom2.wad:MAP01,freedoom2.wad:MAP21,freedoom2.wad:MAP30]"


@pytest.fixture(scope="module")
def doom_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("vizdoom")
    rc = main(["dataset=vizdoom", f"dataset.levels={LEVELS}", "dataset.episodes_per_world=1", "dataset.steps=64",
               f"out_dir={root}", "progress=false"])
    assert rc == 0
    return root


def test_dataset_and_previews(doom_root):
    m = read_manifest(doom_root)
    assert m["splits"] == {"train": ["doom_freedoom2_MAP01-000"], "val": ["doom_freedoom2_MAP21-000"],
                           "test": ["doom_freedoom2_MAP30-000"]}
    assert m["worlds"]["doom:freedoom2.wad:MAP01"]["split"] == "train"
    for split in ("train", "val", "test"):
        png = doom_root / f"preview_{split}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    ep = read_episode(episode_dirs(doom_root, "train")[0])
    a, meta = ep.arrays, ep.meta
    assert a["frames"].shape == (64, 64, 64, 3) and a["frames"].std() > 5     # engine frames, not blank
    assert meta["world"]["kind"] == "doom" and meta["source"]["doom"]["level"] == "MAP01"
    np.testing.assert_allclose(geo.deltas_from_poses(a["pose"]), a["delta"], atol=1e-9)
    geo.check_egomotion_limits(a["delta"])
    np.testing.assert_allclose(a["pose"][:, :2] / geo.DOOM_UNIT_M, np.round(a["pose"][:, :2] / geo.DOOM_UNIT_M),
                               atol=1e-6)                                    # the engine's (warped) positions
    rel = (a["delta_measured"][1:] - a["delta"][1:]) / np.maximum(np.abs(a["delta"][1:]), 1e-9)
    moving = np.abs(a["delta"][1:]) > 1e-3
    assert 0.08 < rel[moving].std() < 0.25                                   # 15 % multiplicative noise
    assert a["local_map"].max() == 255 and a["global_free"].max() > 0


def test_data_config_composes(tmp_path):
    register_schemas()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        for name, target in (("vizdoom", "EpisodeWindowDataModule"), ("vizdoom_long", "LongEpisodeDataModule"),
                             ("vizdoom_triplets", "TripletDataModule")):
            cfg = compose(config_name="train", overrides=[f"data={name}", "model=bvu_recurrent", f"paths.root_dir={tmp_path}",
                                                                f"paths.output_dir={tmp_path / 'out'}"])
            assert cfg.data._target_.endswith(target) and cfg.data.root.endswith("/vizdoom")


def test_datamodules_of_every_stage(doom_root):
    for window in (1, 32):                       # per-frame and recurrent BVU
        dm = EpisodeWindowDataModule(str(doom_root), window=window, batch_size=2)
        dm.setup("fit")
        b = next(iter(dm.train_dataloader()))
        assert b["frames"].shape[1:] == (window, 3, 64, 64) and b["accum_map"].shape[1] == window
    dm = LongEpisodeDataModule(str(doom_root), split="test")
    dm.setup("test")
    b = next(iter(dm.test_dataloader()))
    assert b["frames"].shape[:2] == (1, 64) and b["global_free"].ndim == 3
    dm = TripletDataModule(str(doom_root), batch_size=2, digits_negative=False, r_pos=1.0, r_neg=2.0)
    dm.setup("fit")
    b = next(iter(dm.train_dataloader()))
    assert b["anchor"].shape == (2, 3, 64, 64)
