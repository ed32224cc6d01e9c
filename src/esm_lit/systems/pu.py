"""Place Unit training: the paper's softmax-ratio triplet loss (eq. 3) on (anchor, positive, negative) views.

Batches (data_modules/triplets.py): ``anchor``, ``positive``, ``negative`` (B,3,S,S) float in [-1, 1]; a
``negative`` of shape (B,K,3,S,S) (``data.n_negatives=K``) is mined online: each triplet uses its negative nearest
to the anchor in embedding space (chosen without gradient), the loss is still Eq. 3 on (anchor, positive, that one).
Distance ``mse`` (paper: mean squared difference of the 128-D embeddings) or ``l1`` (authors).
Metrics: ``stage/loss`` and ``stage/triplet_acc`` = fraction of triplets with D(a, p) < D(a, n) (epoch means over
every rank: ``sync_dist`` / torchmetrics). The paper's own evaluation of the PU is loop-closure AP (Figure 6,
``esm-lit evaluate fig6``); the triplet accuracy is its training-time proxy. With ``figures``
(default) every validation epoch writes the distance histograms, example triplets and a per-triplet table into
``<default_root_dir>/figures/`` and logs the figures (``pu_figures.py``; rank 0's share of the triplets).
"""
from __future__ import annotations

from pathlib import Path

import lightning as L
import torch
from torchmetrics import MeanMetric

from esm_lit.models import build_place_net, pair_distance, triplet_loss
from esm_lit.optim import adam_with_schedule, check_choice
from esm_lit.settings import PlaceUnitSystemSettings
from esm_lit.settings._base import takes


def hardest_negative(anchor: torch.Tensor, negatives: torch.Tensor, distance: str) -> torch.Tensor:
    """(B,D) anchors, (B,K,D) candidate negatives -> (B,D): per anchor the candidate at the smallest distance
    (the choice carries no gradient; the picked embeddings do)."""
    B, K, D = negatives.shape
    with torch.no_grad():
        dist = pair_distance(anchor.unsqueeze(1).expand(B, K, D).reshape(B * K, D), negatives.reshape(B * K, D),
                             distance).reshape(B, K)
    return negatives[torch.arange(B, device=negatives.device), dist.argmin(1)]


@takes(PlaceUnitSystemSettings)
class PlaceUnitSystem(L.LightningModule):
    """Triplet training of a place net ("paper", "authors", "small") producing ``dim``-D embeddings. Takes the
    keys of ``settings.PlaceUnitSystemSettings`` (the place unit's, the optimiser's, ``figures``)."""

    def __init__(self, **settings):
        L.LightningModule.__init__(self)  # not super(): settings._base.takes
        s = PlaceUnitSystemSettings.from_dict(settings)
        self.save_hyperparameters(s.asdict())
        check_choice(s.distance, ("mse", "l1"), "distance")
        check_choice(s.schedule, ("none", "step"), "schedule")
        try:
            self.net = build_place_net(s.place_net, image_size=s.image_size, dim=s.dim, **(s.net_kwargs or {}))
        except ValueError as e:
            raise ValueError(f"place_net={s.place_net!r}: {e}") from None
        self.train_acc, self.val_acc, self.test_acc = MeanMetric(), MeanMetric(), MeanMetric()
        self._val_d: list[tuple[torch.Tensor, torch.Tensor]] = []  # (d_pos, d_neg) of this validation epoch
        self._val_examples: dict[str, torch.Tensor] | None = None

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames (B,3,S,S) in [-1, 1] -> embeddings (B, dim)."""
        return self.net(frames)

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        a, p, n = batch["anchor"], batch["positive"], batch["negative"]
        B = a.shape[0]
        mined = n.ndim == 5
        emb = self.net(torch.cat([a, p, n.flatten(0, 1) if mined else n]))  # one pass: shared weights and BN stats
        ea, ep, en = emb[:B], emb[B:2 * B], emb[2 * B:]
        d = self.hparams.distance
        candidates = en.reshape(B, n.shape[1], -1) if mined else None
        if mined:
            en = hardest_negative(ea, candidates, d)
        loss = triplet_loss(ea, ep, en, d)
        d_pos, d_neg = pair_distance(ea, ep, d), pair_distance(ea, en, d)
        correct = (d_pos < d_neg).float()
        if stage == "val" and self.hparams.figures:  # a mined batch shows its first candidate
            shown = pair_distance(ea, candidates[:, 0], d) if mined else d_neg
            self._keep_for_figures(batch, mined, d_pos, d_neg, shown)
        acc = getattr(self, f"{stage}_acc")
        acc.update(correct.detach())
        self.log(f"{stage}/loss", loss, on_step=stage == "train", on_epoch=True, prog_bar=True, batch_size=B,
                 sync_dist=True)
        self.log(f"{stage}/triplet_acc", acc, on_step=False, on_epoch=True, prog_bar=stage == "val", batch_size=B,
                 sync_dist=True)
        return loss

    def _keep_for_figures(self, batch: dict, mined: bool, d_pos: torch.Tensor, d_neg: torch.Tensor,
                          d_shown: torch.Tensor) -> None:
        """Keep this batch's distances; from the first batch also its first triplets as shown (a mined batch: the
        first candidate negative, at its distance ``d_shown``)."""
        self._val_d.append((d_pos.detach().float().cpu(), d_neg.detach().float().cpu()))
        if self._val_examples is None:
            k = min(6, d_pos.shape[0])
            n = batch["negative"][:k, 0] if mined else batch["negative"][:k]
            self._val_examples = {"anchor": batch["anchor"][:k].cpu(), "positive": batch["positive"][:k].cpu(),
                                  "negative": n.cpu(), "d_pos": d_pos[:k].detach().float().cpu(),
                                  "d_neg": d_shown[:k].detach().float().cpu()}

    def on_validation_epoch_start(self) -> None:
        self._val_d, self._val_examples = [], None

    def on_validation_epoch_end(self) -> None:
        tr = self._trainer
        if not self._val_d or tr is None or tr.sanity_checking or not tr.is_global_zero:
            return
        d_pos = torch.cat([p for p, _ in self._val_d]).numpy()
        d_neg = torch.cat([n for _, n in self._val_d]).numpy()
        from esm_lit.artifacts.place_unit_figures import write_validation_outputs  # matplotlib only when figures are drawn

        write_validation_outputs(Path(tr.default_root_dir) / "figures", d_pos, d_neg, self._val_examples,
                                 tr.loggers or None)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "test")

    def predict_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self.net(batch["frames"].flatten(0, 1) if batch["frames"].ndim == 5 else batch["frames"])

    def configure_optimizers(self):
        h = self.hparams
        return adam_with_schedule(self.parameters(), h.lr, h.betas, h.schedule, h.lr_step_size, h.lr_gamma)
