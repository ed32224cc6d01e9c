"""A tiny real LightningModule on the EpisodeWindowDataModule batch contract, to drive the Trainer in tests.

frames (B,T,3,S,S) -> mean colour per step -> linear -> (B,T,N,N) map; loss MSE against accum_map, blended with
``lam`` (a stand-in for the BVU's lambda so sweeps have a real knob). ``raise_above``/``nan_above``: make a sweep
job fail or return NaN when lam exceeds them.
"""
from __future__ import annotations

import lightning as L
import torch


class TinySystem(L.LightningModule):
    def __init__(self, lam: float = 0.5, lr: float = 0.05, map_size: int = 8, dropout: float = 0.1,
                 raise_above: float | None = None, nan_above: float | None = None):
        super().__init__()
        self.save_hyperparameters()
        if raise_above is not None and lam > raise_above:
            raise ValueError(f"model.lam={lam} above raise_above={raise_above} (a failing sweep job)")
        self.net = torch.nn.Sequential(torch.nn.Linear(3, 16), torch.nn.Dropout(dropout),
                                       torch.nn.Linear(16, map_size * map_size))

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        B, T = frames.shape[:2]
        n = self.hparams.map_size
        return torch.sigmoid(self.net(frames.mean(dim=(3, 4)))).view(B, T, n, n)

    def _loss(self, batch) -> torch.Tensor:
        pred = self(batch["frames"])
        target = self.hparams.lam * batch["accum_map"] + (1 - self.hparams.lam) * batch["local_map"]
        loss = torch.nn.functional.mse_loss(pred, target)
        if self.hparams.nan_above is not None and self.hparams.lam > self.hparams.nan_above:
            loss = loss * float("nan")
        return loss

    def training_step(self, batch, batch_idx):
        loss = self._loss(batch)
        self.log("train/loss", loss, on_step=True, on_epoch=True, batch_size=batch["frames"].shape[0])
        return loss

    def validation_step(self, batch, batch_idx):
        self.log("val/loss", self._loss(batch), batch_size=batch["frames"].shape[0], sync_dist=True)

    def test_step(self, batch, batch_idx):
        self.log("test/loss", self._loss(batch), batch_size=batch["frames"].shape[0], sync_dist=True)

    def predict_step(self, batch, batch_idx):
        return self(batch["frames"])

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)
