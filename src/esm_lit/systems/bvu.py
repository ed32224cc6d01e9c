"""BVU training systems: per-frame pretraining and recurrent training with truncated BPTT (paper Sec. III-C, F).

* ``BVUPerFrameSystem``: L2 between ``bvu.predict_single(frame)`` and the current-step GT ``local_map``; with
  ``mapper="biclassi"`` BCE between the per-cell logits and the binarised GT (the Fig. 5 BiClassi baseline).
* ``BVURecurrentSystem``: windows of T steps, L2 at every step against the GT accumulated since the window start
  (``accum_map``); optional teacher forcing (the GT map of step t-1 as the previous state, as the authors' m20);
  truncated BPTT by manual optimization: the window is cut into ``tbptt_k``-step chunks, the state is detached
  between chunks, one optimizer step per chunk (so ``global_step`` counts chunks), gradients clipped by hand,
  the loss logged once per batch.

Batches follow the DataModule contract (data_modules/episode_windows.py): ``frames`` (B,T,3,S,S) in [-1, 1],
``delta`` (B,T,3), ``local_map``/``accum_map`` (B,T,N,N) in [0, 1]. Metric names are ``stage/name``.

Default merge: "gated" (merge.GatedMerge, a confidence-weighted running average). On the quick maze data, at the
same budget, it was the only merge to beat BiClassi on MSE, Cor and MI of Fig. 5 (docs/results.md); the paper's
"tanh" (lambda = 0.5) forgets cells that left the view and stays available as ``merge="tanh"``. The per-frame and
recurrent systems must use the same merge (gated mappers carry a confidence channel).
"""
from __future__ import annotations

import lightning as L
import torch
import torch.nn.functional as F
from torchmetrics import MeanSquaredError, MetricCollection, PearsonCorrCoef

from esm_lit.systems._build import build_bvu
from esm_lit.systems._optim import adam_with_schedule, check_choice, chunk_slices, manual_step
from esm_lit.systems.checkpoints import load_prefixed

def _map_metrics() -> MetricCollection:
    """Raw (un-normalised) cell MSE and Pearson correlation over all cells of the final-step maps."""
    return MetricCollection({"mse": MeanSquaredError(), "corr": PearsonCorrCoef()})


class _BVUSystemBase(L.LightningModule):
    """Shared construction (the BVU from plain settings), metrics per stage and the optimizer."""

    def __init__(self, mapper: str, merge: str, lam: float, image_size: int, map_size: int, map_extent: float,
                 state_upsample: int, mapper_kwargs: dict | None, merge_kwargs: dict | None, lr: float,
                 betas: tuple[float, float], schedule: str, lr_step_size: int, lr_gamma: float):
        super().__init__()
        self.bvu = build_bvu(mapper, merge, image_size, map_size, map_extent, state_upsample, lam, mapper_kwargs,
                             merge_kwargs)
        check_choice(schedule, ("none", "step"), "schedule")
        self.train_metrics = _map_metrics().clone(prefix="train/")
        self.val_metrics = _map_metrics().clone(prefix="val/")
        self.test_metrics = _map_metrics().clone(prefix="test/")

    def _update_metrics(self, stage: str, pred: torch.Tensor, target: torch.Tensor) -> None:
        m = getattr(self, f"{stage}_metrics")
        m.update(pred.detach().reshape(-1).float(), target.detach().reshape(-1).float())
        self.log_dict(m, on_step=False, on_epoch=True, batch_size=pred.shape[0])

    def configure_optimizers(self):
        h = self.hparams
        params = [p for p in self.parameters() if p.requires_grad]
        return adam_with_schedule(params, h.lr, h.betas, h.schedule, h.lr_step_size, h.lr_gamma)


class BVUPerFrameSystem(_BVUSystemBase):
    """Per-frame pretraining of the BVU mapper (batches of any T; every step is an independent sample)."""

    def __init__(self, mapper: str = "small", merge: str = "gated", lam: float = 0.5, image_size: int = 64,
                 map_size: int = 32, map_extent: float = 7.68, state_upsample: int = 1,
                 mapper_kwargs: dict | None = None, merge_kwargs: dict | None = None, lr: float = 2e-3,
                 betas: tuple[float, float] = (0.5, 0.999), schedule: str = "none", lr_step_size: int = 15000,
                 lr_gamma: float = 0.1):
        super().__init__(mapper, merge, lam, image_size, map_size, map_extent, state_upsample, mapper_kwargs,
                         merge_kwargs, lr, betas, schedule, lr_step_size, lr_gamma)
        self.save_hyperparameters()
        if mapper == "chance":
            raise ValueError("mapper='chance' has nothing to train")
        self.binary = mapper == "biclassi"

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames (B,3,S,S) in [-1, 1] -> per-frame free-space belief (B,N,N) in [0, 1]."""
        if self.binary:
            return torch.sigmoid(self.bvu.mapper(frames)[0])
        return self.bvu.predict_single(frames)

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        frames = batch["frames"].flatten(0, 1)
        target = batch["local_map"].flatten(0, 1)
        if self.binary:
            logits = self.bvu.mapper(frames)[0]
            loss = F.binary_cross_entropy_with_logits(logits, (target > 0.5).to(logits.dtype))
            pred = torch.sigmoid(logits)
        else:
            pred = self.bvu.predict_single(frames)
            loss = F.mse_loss(pred, target)
        self.log(f"{stage}/loss", loss, on_step=stage == "train", on_epoch=True, prog_bar=True,
                 batch_size=frames.shape[0])
        self._update_metrics(stage, pred, target)
        return loss

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self._step(batch, "train")

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "test")

    def predict_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        B, T = batch["frames"].shape[:2]
        return self(batch["frames"].flatten(0, 1)).unflatten(0, (B, T))


class BVURecurrentSystem(_BVUSystemBase):
    """Recurrent BVU training over windows with truncated BPTT (manual optimization).

    tbptt_k: chunk length in steps (None/0: the whole window in one chunk); grad_clip: max gradient norm (0: off);
    teacher_forcing: use the GT accumulated map of step t-1 as m_{t-1}; init_from: a checkpoint (e.g. of
    ``BVUPerFrameSystem``) whose ``init_prefix`` entries are loaded into ``bvu_init_target`` ("mapper" or "bvu")
    with strict key checks.
    """

    def __init__(self, mapper: str = "small", merge: str = "gated", lam: float = 0.5, image_size: int = 64,
                 map_size: int = 32, map_extent: float = 7.68, state_upsample: int = 1,
                 mapper_kwargs: dict | None = None, merge_kwargs: dict | None = None, lr: float = 2e-3,
                 betas: tuple[float, float] = (0.5, 0.999), schedule: str = "none", lr_step_size: int = 15000,
                 lr_gamma: float = 0.1, tbptt_k: int | None = 8, grad_clip: float = 1.0,
                 teacher_forcing: bool = False, init_from: str | None = None, init_prefix: str = "bvu.mapper.",
                 bvu_init_target: str = "mapper"):
        super().__init__(mapper, merge, lam, image_size, map_size, map_extent, state_upsample, mapper_kwargs,
                         merge_kwargs, lr, betas, schedule, lr_step_size, lr_gamma)
        self.save_hyperparameters()
        self.automatic_optimization = False
        check_choice(bvu_init_target, ("mapper", "bvu"), "bvu_init_target")
        if init_from:
            load_prefixed(self.bvu.mapper if bvu_init_target == "mapper" else self.bvu, init_from, init_prefix)

    def forward(self, frames: torch.Tensor, delta: torch.Tensor, state: torch.Tensor | None = None):
        """frames (B,T,3,S,S), delta (B,T,3) -> (beliefs (B,T,N,N) in [0, 1], final state)."""
        return self.bvu(frames, delta, state)

    def _teacher(self, batch: dict) -> torch.Tensor | None:
        if not self.hparams.teacher_forcing:
            return None
        acc = batch["accum_map"]
        return torch.cat([torch.zeros_like(acc[:, :1]), acc[:, :-1]], dim=1)

    def training_step(self, batch: dict, batch_idx: int) -> None:
        opt = self.optimizers()
        sched = self.lr_schedulers()
        frames, delta, target = batch["frames"], batch["delta"], batch["accum_map"]
        teacher = self._teacher(batch)
        B, T = frames.shape[:2]
        state = self.bvu.init_state(B, device=frames.device, dtype=frames.dtype)
        total, last = frames.new_zeros(()), None
        for sl in chunk_slices(T, self.hparams.tbptt_k):
            beliefs, state = self.bvu(frames[:, sl], delta[:, sl], state,
                                      None if teacher is None else teacher[:, sl])
            loss = F.mse_loss(beliefs, target[:, sl])
            manual_step(self, opt, sched, loss, self.hparams.grad_clip)
            state = state.detach()
            total = total + loss.detach() * (sl.stop - sl.start)
            last = beliefs[:, -1]
        self.log("train/loss", total / T, on_step=True, on_epoch=True, prog_bar=True, batch_size=B)
        self._update_metrics("train", last, target[:, -1])

    def _eval(self, batch: dict, stage: str) -> torch.Tensor:
        beliefs, _ = self.bvu(batch["frames"], batch["delta"])
        target = batch["accum_map"]
        loss = F.mse_loss(beliefs, target)
        self.log(f"{stage}/loss", loss, on_epoch=True, prog_bar=stage == "val", batch_size=beliefs.shape[0])
        self._update_metrics(stage, beliefs[:, -1], target[:, -1])
        return beliefs

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "test")

    def predict_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self.bvu(batch["frames"], batch["delta"])[0]
