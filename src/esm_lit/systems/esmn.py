"""ESMNSystem: the composite Egocentric Spatial Memory Network (HDU + BVU + PU + GU + correction) over long episodes.

Holds the BVU, Place Unit and corrector nn.Modules (never nested LightningModules) built from plain settings
(``esmn_core.ESMN_DEFAULTS``), optionally loaded from their pretraining checkpoints by state-dict prefix with
strict key checks, each part frozen or not. The step loop is ``esmn_core.ESMNCore`` (shared with ``ESMNStream``).

Batches: ``LongEpisodeDataModule`` (batch size 1): ``frames`` (1,T,3,S,S), ``delta``/``delta_measured`` (1,T,3),
``pose`` (1,T,3) true world poses, ``global_free`` (1,Hg,Wg), ``global_origin`` (1,2), ``global_cell`` (1,).

Fine-tuning: truncated BPTT by manual optimization over ``tbptt_k``-step chunks (BVU state and memory detached
between chunks, one optimizer step per chunk, gradients clipped by hand, loss logged once per batch). The loss at
step t is the L2 between the local belief m_t and the GT of what had been seen by t, cut out at the true pose
(``targets.seen_windows``; episodes generated without ``dataset.maps.global_every`` fall back to the whole
episode's world map, ``targets.world_windows``).
Validation/test: the whole episode without gradients; ``stage/loss`` is the training loss over all its steps,
``stage/global_mse`` and ``stage/global_corr`` compare the final
egocentric global map with the GT cut out at the true final pose; ``stage/loop_closures`` counts detections.
"""
from __future__ import annotations

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from torchmetrics import MeanMetric, MeanSquaredError, PearsonCorrCoef

from esm_lit.systems._optim import adam_with_schedule, check_choice, chunk_slices, manual_step
from esm_lit.systems.checkpoints import load_prefixed
from esm_lit.systems.esmn_core import ESMN_DEFAULTS, ESMNCore, build_core, build_parts
from esm_lit.systems.targets import seen_windows, world_windows

PARTS = ("bvu", "place_net", "corrector")


class ESMNSystem(L.LightningModule):
    """The composite ESMN. Settings of the parts: see ``esmn_core.ESMN_DEFAULTS`` (same keyword names).

    bvu_ckpt / pu_ckpt / corrector_ckpt: pretraining checkpoints, loaded with ``bvu_prefix`` ("bvu." of a BVU
    system), ``pu_prefix`` ("net." of a PlaceUnitSystem), ``corrector_prefix`` ("corrector." of a CorrectorSystem);
    correct_size: the memory window (cells) the corrector sees (None = all of it); correct_gap: minimum steps between
    two corrections; state_from_memory: the BVU reads its previous state from the GU memory (paper) or keeps its
    own; freeze_*: keep that part's weights (and BatchNorm statistics) fixed; egomotion: "measured" (HDU with noise)
    or "true"; sequence_length / sequence_step_m / sequence_turn_m: loop-closure queries compare sequences of views
    aligned by measured progress (``sequence_matching.SequenceSpec``; length 1, the default, is the paper's single
    view).
    """

    def __init__(self, mapper: str = "small", merge: str = "tanh", lam: float = 0.5, image_size: int = 64,
                 map_size: int = 32, map_extent: float = 7.68, state_upsample: int = 1,
                 mapper_kwargs: dict | None = None, merge_kwargs: dict | None = None,
                 place_net: str = "small", pu_dim: int = 128, pu_kwargs: dict | None = None, distance: str = "mse",
                 memory: str = "world", memory_size: int = 500, store_embeddings: bool = True,
                 loop_closure: bool = True, radius_m: float = float(np.sqrt(10.0)), recent_window: int = 80,
                 alpha: float = 0.9, sequence_length: int = 1, sequence_step_m: float = 0.15,
                 sequence_turn_m: float = 1.0, corrector: str = "none", corrector_kwargs: dict | None = None,
                 history: int = 4, history_every: int = 16, correct_size: int | None = 64, correct_gap: int = 80,
                 state_from_memory: bool = True, bvu_ckpt: str | None = None, bvu_prefix: str = "bvu.", pu_ckpt: str | None = None,
                 pu_prefix: str = "net.", corrector_ckpt: str | None = None, corrector_prefix: str = "corrector.",
                 freeze_bvu: bool = False, freeze_pu: bool = True, freeze_corrector: bool = True,
                 egomotion: str = "measured", lr: float = 2e-3, betas: tuple[float, float] = (0.5, 0.999),
                 schedule: str = "none", lr_step_size: int = 15000, lr_gamma: float = 0.1, tbptt_k: int = 32,
                 grad_clip: float = 1.0):
        super().__init__()
        self.save_hyperparameters()
        self.automatic_optimization = False
        # `model.egomotion=true` on the command line arrives as a YAML boolean (a str field then holds "True")
        self.hparams.egomotion = check_choice(str(egomotion).lower(), ("measured", "true"), "egomotion")
        check_choice(schedule, ("none", "step"), "schedule")
        settings = self.settings()
        parts = build_parts(settings)
        self.bvu, self.place_net, self.corrector = parts["bvu"], parts["place_net"], parts["corrector"]
        for part, ckpt, prefix in (("bvu", bvu_ckpt, bvu_prefix), ("place_net", pu_ckpt, pu_prefix),
                                   ("corrector", corrector_ckpt, corrector_prefix)):
            if ckpt:
                module = getattr(self, part)
                if module is None:
                    raise ValueError(f"{part} checkpoint {ckpt} given but the composite has no {part} "
                                     f"(set place_net / corrector)")
                load_prefixed(module, ckpt, prefix)
        self._frozen = [p for p, f in (("bvu", freeze_bvu), ("place_net", freeze_pu),
                                       ("corrector", freeze_corrector)) if f and getattr(self, p) is not None]
        for p in self._frozen:
            getattr(self, p).requires_grad_(False)
        self.core: ESMNCore = build_core(parts, settings)
        self.train_loss = MeanMetric()
        for stage in ("val", "test"):
            setattr(self, f"{stage}_mse", MeanSquaredError())
            setattr(self, f"{stage}_corr", PearsonCorrCoef())
            setattr(self, f"{stage}_closures", MeanMetric())
            setattr(self, f"{stage}_loss", MeanMetric())

    def settings(self) -> dict:
        """The part settings (keys of ESMN_DEFAULTS) from the hyperparameters."""
        return {k: self.hparams[k] for k in ESMN_DEFAULTS}

    def train(self, mode: bool = True):
        """Frozen parts stay in eval mode (their BatchNorm statistics do not move)."""
        super().train(mode)
        self._freeze_modes()
        return self

    def _freeze_modes(self) -> None:
        for p in getattr(self, "_frozen", []):
            getattr(self, p).eval()

    def forward(self, frames: torch.Tensor, delta: torch.Tensor, start_pose=(0.0, 0.0, 0.0)) -> dict:
        """Run one episode: frames (1,T,3,S,S), delta (1,T,3) measured egomotion -> {"local": (1,T,N,N),
        "global": (1,H,W) final egocentric global map, "matches": [LoopClosureMatch]}."""
        self.core.reset(start_pose)
        locals_ = [self.core.step(frames[:, t], delta[:, t])["local"] for t in range(frames.shape[1])]
        return {"local": torch.stack(locals_, 1), "global": self.core.global_map(), "matches": self.core.matches}

    def _delta(self, batch: dict) -> torch.Tensor:
        return batch["delta_measured"] if self.hparams.egomotion == "measured" else batch["delta"]

    def _targets(self, batch: dict, poses: torch.Tensor, size: int, cell: float) -> torch.Tensor:
        return world_windows(batch["global_free"][0], poses, batch["global_origin"][0],
                             float(batch["global_cell"][0]), size, cell)

    def _local_targets(self, batch: dict, cell: float) -> torch.Tensor:
        """(T,N,N) the local-map targets: what was seen by each step (``targets.seen_windows``) when the episode
        stores it, else the whole episode's world map cut out at the true poses."""
        seen = seen_windows(batch, self.hparams.map_size, cell)
        return seen if seen is not None else self._targets(batch, batch["pose"][0], self.hparams.map_size, cell)

    def on_train_batch_start(self, batch: dict, batch_idx: int) -> None:
        self._freeze_modes()  # Lightning restores recorded module modes at fit start; re-apply every batch

    def training_step(self, batch: dict, batch_idx: int) -> None:
        opt = self.optimizers()
        sched = self.lr_schedulers()
        frames, delta = batch["frames"], self._delta(batch)
        if frames.shape[0] != 1:
            raise ValueError(f"ESMNSystem runs one episode per batch (batch size 1), got {frames.shape[0]}")
        T = frames.shape[1]
        cell = self.hparams.map_extent / self.hparams.map_size
        target = self._local_targets(batch, cell).to(frames.dtype)
        self.core.reset(batch["pose"][0, 0].detach().double().cpu().numpy())
        total = frames.new_zeros(())
        for sl in chunk_slices(T, self.hparams.tbptt_k):
            locals_ = torch.cat([self.core.step(frames[:, t], delta[:, t])["local"] for t in range(sl.start, sl.stop)])
            loss = F.mse_loss(locals_, target[sl])
            manual_step(self, opt, sched, loss, self.hparams.grad_clip)
            self.core.detach()
            total = total + loss.detach() * (sl.stop - sl.start)
        self.train_loss.update(total / T)
        self.log("train/loss", total / T, on_step=True, on_epoch=True, prog_bar=True, batch_size=1)

    def _eval(self, batch: dict, stage: str) -> None:
        out = self(batch["frames"], self._delta(batch), batch["pose"][0, 0].detach().double().cpu().numpy())
        cell = self.hparams.map_extent / self.hparams.map_size
        local_gt = self._local_targets(batch, cell)
        getattr(self, f"{stage}_loss").update(F.mse_loss(out["local"][0].float(), local_gt.float()))
        self.log(f"{stage}/loss", getattr(self, f"{stage}_loss"), prog_bar=True, batch_size=1)
        gt = self._targets(batch, batch["pose"][0, -1:], self.hparams.memory_size, cell)
        pred = out["global"].reshape(-1).float()
        getattr(self, f"{stage}_mse").update(pred, gt.reshape(-1).float())
        getattr(self, f"{stage}_corr").update(pred, gt.reshape(-1).float())
        getattr(self, f"{stage}_closures").update(float(len(out["matches"])))
        self.log(f"{stage}/global_mse", getattr(self, f"{stage}_mse"), batch_size=1)
        self.log(f"{stage}/global_corr", getattr(self, f"{stage}_corr"), batch_size=1)
        self.log(f"{stage}/loop_closures", getattr(self, f"{stage}_closures"), batch_size=1)

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "test")

    def predict_step(self, batch: dict, batch_idx: int) -> dict:
        out = self(batch["frames"], self._delta(batch), batch["pose"][0, 0].detach().double().cpu().numpy())
        return {"global": out["global"], "matches": [(m.step, m.match, m.score) for m in out["matches"]]}

    def configure_optimizers(self):
        params = [p for p in self.parameters() if p.requires_grad]
        if not params:
            raise ValueError("ESMNSystem: every part is frozen (freeze_bvu/freeze_pu/freeze_corrector); nothing "
                             "to fine-tune")
        h = self.hparams
        return adam_with_schedule(params, h.lr, h.betas, h.schedule, h.lr_step_size, h.lr_gamma)
