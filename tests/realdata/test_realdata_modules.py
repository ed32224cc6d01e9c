"""The real-data DataModules from their Hydra configs (conf/data/{authors,twod3ds}.yaml), through a real Trainer."""
from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from esm_lit.episodes import EpisodeError

CONF = Path(__file__).resolve().parents[2] / "conf" / "data"


def _cfg(name: str, tmp_path: Path, **over):
    cfg = OmegaConf.create({"paths": {"data_dir": str(tmp_path / "data")},
                            "data": OmegaConf.load(CONF / f"{name}.yaml")})
    for k, v in over.items():
        OmegaConf.update(cfg, f"data.{k}", v, merge=False, force_add=True)
    return cfg.data


def _fit_one_step(dm, map_extent):
    from esm_lit.systems.bvu import BVURecurrentSystem
    model = BVURecurrentSystem(mapper="small", image_size=32, map_size=32, map_extent=map_extent, tbptt_k=16)
    trainer = L.Trainer(fast_dev_run=1, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(model, datamodule=dm)
    return trainer


def _authors_dm(authors_dir, tmp_path):
    cfg = _cfg("authors", tmp_path, root=str(authors_dir), worlds={"train": [2]}, stored_image_size=[24, 32],
               image_size=32, batch_size=1)
    return instantiate(cfg, _convert_="all")


@pytest.mark.slow
def test_authors_config_fits(authors_dir, tmp_path):
    trainer = _fit_one_step(_authors_dm(authors_dir, tmp_path), 15.36)
    assert trainer.state.finished


def test_authors_config_serves_windows(authors_dir, tmp_path):
    dm = _authors_dm(authors_dir, tmp_path)
    dm.setup("fit")
    assert (tmp_path / "data" / "authors_episodes" / "train" / "world2" / "meta.json").exists()
    assert dm.val_dataloader() == []
    b = next(iter(dm.train_dataloader()))
    assert tuple(b["frames"].shape) == (1, 32, 3, 32, 32) and tuple(b["accum_map"].shape) == (1, 32, 32, 32)
    # accum_map targets are the authors' map_global window (converted), delta ours
    np.testing.assert_allclose(b["delta"][0, 2].numpy(), [0.0, -0.1, 0.0], atol=1e-6)


@pytest.fixture
def twod3ds_dm(tmp_path):
    from esm_lit.realdata.export_twod3ds import export_sim_trajectory
    from esm_lit.sim.world import World
    w = World("room", segments=[[-4, -3, 4, -3], [4, -3, 4, 3], [4, 3, -4, 3], [-4, 3, -4, -3]], thickness=0.2,
              height=2.5, texture=0, decal=-1, blocks_laser=True)
    t = np.arange(36)
    poses = np.stack([-3 + 0.1 * t, 0 * t, 0.05 * t], 1)
    export_sim_trajectory(w, poses, tmp_path / "src" / "area_1", "a", width=32, height=24)
    export_sim_trajectory(w, poses[::-1].copy(), tmp_path / "src" / "area_5a", "b", width=32, height=24)
    cfg = _cfg("twod3ds", tmp_path, root=str(tmp_path / "src"),
               areas={"train": ["area_1"], "test": ["area_5a"]}, stored_image_size=[24, 32], image_size=32,
               batch_size=1)
    return instantiate(cfg, _convert_="all")


@pytest.mark.slow
def test_twod3ds_config_fits(twod3ds_dm):
    assert _fit_one_step(twod3ds_dm, 7.68).state.finished


def test_twod3ds_config_serves_windows(twod3ds_dm):
    dm = twod3ds_dm
    dm.setup("test")
    assert len(dm.dataset("test")) == 1  # one 32-step window (starts 0) in the 36-frame test trajectory


def test_unset_root_names_the_key(tmp_path):
    dm = instantiate(_cfg("twod3ds", tmp_path, root=None), _convert_="all")
    with pytest.raises(EpisodeError, match="data.root"):
        dm.prepare_data()
