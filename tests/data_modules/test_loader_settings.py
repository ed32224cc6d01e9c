"""The DataModules refuse loader settings out of range when built (before any data is read), naming the config key;
``val_split=None`` fits without validation and is an error for ``trainer.validate``."""
from __future__ import annotations

import lightning as L
import pytest
import torch

from data_modules.episode_windows import EpisodeWindowDataModule
from data_modules.long_episodes import LongEpisodeDataModule
from data_modules.triplets import TripletDataModule
from esm_lit.episodes import EpisodeError


@pytest.mark.parametrize("cls", [EpisodeWindowDataModule, TripletDataModule])
@pytest.mark.parametrize("kw, message", [({"batch_size": 0}, r"data\.batch_size=0: must be an integer >= 1"),
                                         ({"batch_size": -2}, r"data\.batch_size=-2"),
                                         ({"batch_size": 2.5}, r"data\.batch_size=2\.5"),
                                         ({"num_workers": -1}, r"data\.num_workers=-1: must be an integer >= 0")])
def test_loader_settings_are_checked_when_built(cls, kw, message, tmp_path):
    with pytest.raises(ValueError, match=message):
        cls(str(tmp_path / "never_read"), **kw)  # the folder does not exist: nothing is read before the check


def test_window_and_max_steps_are_checked_when_built(tmp_path):
    with pytest.raises(ValueError, match=r"data\.window=0: must be an integer >= 1"):
        EpisodeWindowDataModule(str(tmp_path), window=0)
    with pytest.raises(ValueError, match=r"data\.num_workers=-1"):
        LongEpisodeDataModule(str(tmp_path), num_workers=-1)
    with pytest.raises(ValueError, match=r"data\.max_steps=0: must be an integer >= 1, or null"):
        LongEpisodeDataModule(str(tmp_path), max_steps=0)
    LongEpisodeDataModule(str(tmp_path), max_steps=None)
    EpisodeWindowDataModule(str(tmp_path), batch_size=1, num_workers=0, window=1)


class _Mean(L.LightningModule):
    """Fits a scalar to the mean local map; logs val/loss when it validates."""

    def __init__(self):
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(()))
        self.validated = 0

    def training_step(self, batch, batch_idx):
        return ((batch["local_map"] - self.w) ** 2).mean()

    def validation_step(self, batch, batch_idx):
        self.validated += 1
        self.log("val/loss", ((batch["local_map"] - self.w) ** 2).mean())

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def _trainer():
    return L.Trainer(max_epochs=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                     enable_model_summary=False, accelerator="cpu", num_sanity_val_steps=2)


def test_val_split_none_fits_without_validation(dataset_root):
    model = _Mean()
    dm = EpisodeWindowDataModule(str(dataset_root), window=8, batch_size=4, image_size=8, val_split=None)
    trainer = _trainer()
    trainer.fit(model, datamodule=dm)
    assert trainer.global_step > 0 and model.validated == 0
    with pytest.raises(EpisodeError, match="no val split configured"):
        _trainer().validate(model, datamodule=dm)
    with_val = _Mean()
    _trainer().fit(with_val, datamodule=EpisodeWindowDataModule(str(dataset_root), window=8, batch_size=4,
                                                                image_size=8))
    assert with_val.validated > 0  # the control: a val split is validated
