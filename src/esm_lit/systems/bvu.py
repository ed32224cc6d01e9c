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

Metrics (epoch level, reduced across DDP ranks by torchmetrics / ``sync_dist``):

* ``{stage}/loss`` (every stage);
* ``val|test/map_mse``, ``/map_cor``, ``/map_mi``, ``/map_count``: the paper's Figure-5 metrics (``MapMSE``,
  ``MapCorrelation``, ``MapMutualInformation``: per-map mat2gray, all cells, mean over windows) of the window's
  final-step map against the GT accumulated over the window, the window unrolled through the BVU from an empty
  state (``evaluation/fig5.py`` at t = T, e.g. 32; with T = 1 the per-frame map against the current-step GT);
* ``{stage}/cell_mse_raw``, ``/cell_corr_raw``: un-normalised MSE and Pearson r over all cells of the final-step
  maps of the stage's batches (of the per-frame maps for the per-frame system).

Default merge: "gated" (merge.GatedMerge, a confidence-weighted running average), chosen in
docs/notes/2026-12-merge-comparison.md; the paper's "tanh" (lambda = 0.5) forgets cells that left the view and stays
available as ``merge="tanh"``. The per-frame and recurrent systems must use the same merge (gated mappers carry a
confidence channel).
"""
from __future__ import annotations

import lightning as L
import torch
import torch.nn.functional as F
from torchmetrics import MeanSquaredError, MetricCollection, PearsonCorrCoef

from esm_lit.checkpoints import bvu_settings, load_prefixed, read_checkpoint, resolve_settings
from esm_lit.metrics import MapCorrelation, MapMSE, MapMutualInformation
from esm_lit.models.bvu_factory import build_bvu
from esm_lit.models.merge import DEFAULT_LAM, MERGES, GatedMerge, merge_uses_lam
from esm_lit.optim import adam_with_schedule, check_choice, chunk_slices, manual_step
from esm_lit.settings import (RECURRENT_ARCH_KEYS, BVUPerFrameSettings, BVURecurrentSettings, BVUSettings,
                              OptimSettings)
from esm_lit.settings._base import keyword_defaults, takes

#: mappers that come with their own fixed merge (``build_bvu``): ``merge`` and ``lam`` are not used
FIXED_MERGE_MAPPERS = ("biclassi", "chance")


def _raw_metrics() -> MetricCollection:
    """Raw (un-normalised) cell MSE and Pearson correlation over all cells of the final-step maps."""
    return MetricCollection({"cell_mse_raw": MeanSquaredError(), "cell_corr_raw": PearsonCorrCoef()},
                            compute_groups=False)


def _mean_only(base: type) -> type:
    """A PairMapMetric whose ``compute`` returns only the mean over maps (a 0-dim tensor Lightning can log)."""

    class _Mean(base):
        def compute(self):
            return super().compute()[self.key]

    _Mean.__name__ = _Mean.__qualname__ = f"{base.__name__}Mean"
    return _Mean


MapMSEMean, MapCorrelationMean, MapMutualInformationMean = (_mean_only(c) for c in
                                                           (MapMSE, MapCorrelation, MapMutualInformation))


class _MapCount(MapMSE):
    """Number of maps a paper map metric has seen (all ranks)."""

    def compute(self):
        return super().compute()["count"]


def paper_map_metrics() -> MetricCollection:
    """The paper's map metrics as torchmetrics (``map_mse``, ``map_cor``, ``map_mi``, ``map_count``); update with
    (B,N,N) predicted and GT maps, each map mat2gray-normalised over all its cells, as ``evaluation/fig5.py``."""
    return MetricCollection({"map_mse": MapMSEMean(), "map_cor": MapCorrelationMean(),
                             "map_mi": MapMutualInformationMean(), "map_count": _MapCount()}, compute_groups=False)


def resolve_merge_settings(mapper: str, merge: str, lam: float | None,
                           merge_kwargs: dict | None) -> tuple[float, dict]:
    """(lam for ``build_bvu``, merge keywords) from the model settings; ValueError naming the ``model.`` key of a
    setting the chosen merge does not use (e.g. ``model.lam`` with merge="clamp") or of two that disagree.

    lam None: the merge's default (``DEFAULT_LAM``). Mappers with a fixed merge (``FIXED_MERGE_MAPPERS``) take
    neither ``merge`` nor ``lam``.
    """
    kw = dict(merge_kwargs or {})
    if mapper in FIXED_MERGE_MAPPERS:
        return DEFAULT_LAM, kw
    if merge not in MERGES:
        raise ValueError(f"model.merge={merge!r}: choose one of {sorted(MERGES)}")
    if not merge_uses_lam(merge):
        if lam is not None:
            raise ValueError(f"model.lam: merge={merge!r} does not use lam (leave model.lam unset/null, or choose "
                             f"a merge with a lambda: {[m for m in MERGES if merge_uses_lam(m)]})")
        if "lam" in kw:
            raise ValueError(f"model.merge_kwargs.lam: merge={merge!r} does not use lam")
        return DEFAULT_LAM, kw
    if lam is not None and "lam" in kw and float(kw["lam"]) != float(lam):
        raise ValueError(f"model.lam={lam} and model.merge_kwargs.lam={kw['lam']} disagree; give one")
    value = float(kw.pop("lam", DEFAULT_LAM if lam is None else lam))
    if not 0.0 < value < 1.0:
        raise ValueError(f"model.lam={value} must lie in (0, 1)")
    kw["lam"] = value
    return value, kw


class _BVUSystemBase(L.LightningModule):
    """Shared construction (the BVU from plain settings), metrics per stage and the optimizer."""

    def __init__(self, bvu: BVUSettings, optim: OptimSettings):
        super().__init__()
        build_lam, kw = resolve_merge_settings(bvu.mapper, bvu.merge, bvu.lam, bvu.merge_kwargs)
        self.bvu = build_bvu(bvu.replace(lam=build_lam, merge_kwargs=kw))
        check_choice(optim.schedule, ("none", "step"), "schedule")
        self._lam = build_lam if bvu.mapper not in FIXED_MERGE_MAPPERS and merge_uses_lam(bvu.merge) else None
        for stage in ("train", "val", "test"):
            setattr(self, f"{stage}_metrics", _raw_metrics().clone(prefix=f"{stage}/"))
        for stage in ("val", "test"):
            setattr(self, f"{stage}_maps", paper_map_metrics().clone(prefix=f"{stage}/"))

    def _record_lam(self) -> None:
        """After save_hyperparameters: lam=None is saved as the lambda the merge was built with."""
        if self.hparams.get("lam") is None:
            self.hparams["lam"] = self._lam

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        """A gated-merge checkpoint saved before the merge had a lambda loads with lam = 0.5 (its rule then)."""
        sd = checkpoint.get("state_dict", {})
        key = "bvu.merge.lam_logit"
        if isinstance(self.bvu.merge, GatedMerge) and key not in sd and any(k.startswith("bvu.") for k in sd):
            sd[key] = torch.zeros(())  # logit(0.5)

    def _update_metrics(self, stage: str, pred: torch.Tensor, target: torch.Tensor) -> None:
        """Raw cell metrics of pred/target (any shape) for ``stage``."""
        m = getattr(self, f"{stage}_metrics")
        m.update(pred.detach().reshape(-1).float(), target.detach().reshape(-1).float())
        self.log_dict(m, on_step=False, on_epoch=True, batch_size=pred.shape[0])

    def _update_map_metrics(self, stage: str, final: torch.Tensor, target: torch.Tensor) -> None:
        """Paper map metrics of the final-step maps (B,N,N) against the GT (B,N,N), as fig5 at t = T."""
        m = getattr(self, f"{stage}_maps")
        m.update(final.detach(), target.detach())
        self.log_dict(m, on_step=False, on_epoch=True, batch_size=final.shape[0])

    def configure_optimizers(self):
        h = self.hparams
        params = [p for p in self.parameters() if p.requires_grad]
        return adam_with_schedule(params, h.lr, h.betas, h.schedule, h.lr_step_size, h.lr_gamma)


@takes(BVUPerFrameSettings)
class BVUPerFrameSystem(_BVUSystemBase):
    """Per-frame pretraining of the BVU mapper (batches of any T; every step is an independent sample). Takes the
    keys of ``settings.BVUPerFrameSettings`` (the BVU's and the optimiser's)."""

    def __init__(self, **settings):
        s = BVUPerFrameSettings.from_dict(settings)
        _BVUSystemBase.__init__(self, s.part("bvu"), s.part("optim"))  # not super(): settings._base.takes
        self.save_hyperparameters(s.asdict())
        self._record_lam()
        if s.mapper == "chance":
            raise ValueError("mapper='chance' has nothing to train")
        self.binary = s.mapper == "biclassi"

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames (B,3,S,S) in [-1, 1] -> per-frame free-space belief (B,N,N) in [0, 1]."""
        if self.binary:
            return torch.sigmoid(self.bvu.mapper(frames)[0])
        return self.bvu.predict_single(frames)

    def _step(self, batch: dict, stage: str) -> torch.Tensor:
        B, T = batch["frames"].shape[:2]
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
                 batch_size=frames.shape[0], sync_dist=True)
        self._update_metrics(stage, pred, target)
        if stage != "train":
            if T == 1 and not self.binary:  # one merge from the empty state is the per-frame map
                final = pred.reshape(B, *pred.shape[-2:])
            else:  # the window unrolled as evaluation/fig5.py does (BiClassi: its union of thresholded maps)
                final = self.bvu(batch["frames"], batch["delta"])[0][:, -1]
            self._update_map_metrics(stage, final, batch["accum_map"][:, -1])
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


@takes(BVURecurrentSettings, unset=RECURRENT_ARCH_KEYS)
class BVURecurrentSystem(_BVUSystemBase):
    """Recurrent BVU training over windows with truncated BPTT (manual optimization). Takes the keys of
    ``settings.BVURecurrentSettings``; the architecture keys (``RECURRENT_ARCH_KEYS``) default to None: from
    ``init_from``.

    tbptt_k: chunk length in steps (None: the whole window in one chunk; 0 is refused by the config check);
    grad_clip: max gradient norm (0: off); teacher_forcing: use the GT accumulated map of step t-1 as m_{t-1};
    init_from: a checkpoint (e.g. of ``BVUPerFrameSystem``) whose ``init_prefix`` entries are loaded into
    ``bvu_init_target`` ("mapper" or "bvu") with strict key checks.
    """

    #: built-in architecture, for the settings left null without an ``init_from`` checkpoint (the definition's
    #: defaults: the paper mapper, the gated merge, 32 cells)
    ARCH_DEFAULTS = {k: BVURecurrentSettings.defaults()[k] for k in RECURRENT_ARCH_KEYS}

    def __init__(self, **settings):
        BVURecurrentSettings.check_keys(settings)
        given = {**keyword_defaults(BVURecurrentSettings, RECURRENT_ARCH_KEYS), **settings}
        init_from = given["init_from"]
        ckpt = read_checkpoint(init_from) if init_from else None  # read once: its settings, then its weights
        # the checkpoint records the architecture built, not the nulls
        s = BVURecurrentSettings.from_dict({**given, **self._architecture(given, init_from, ckpt)})
        _BVUSystemBase.__init__(self, s.part("bvu"), s.part("optim"))  # not super(): settings._base.takes
        self.save_hyperparameters(s.asdict())
        self._record_lam()
        self.automatic_optimization = False
        check_choice(s.bvu_init_target, ("mapper", "bvu"), "bvu_init_target")
        if init_from:
            load_prefixed(self.bvu.mapper if s.bvu_init_target == "mapper" else self.bvu, init_from, s.init_prefix,
                          ckpt=ckpt)

    @classmethod
    def _architecture(cls, given: dict, init_from: str | None, ckpt: dict | None = None) -> dict:
        """Mapper, merge and map settings: those given (not None), else ``init_from``'s (the checkpoint this run
        starts from, e.g. a pretrained BVU; ``ckpt``: its contents when already read), else ``ARCH_DEFAULTS``. A
        given value that disagrees with the checkpoint, or an ``image_size`` other than the checkpoint's, is a
        ValueError naming the key."""
        sources = []
        if init_from:
            found = bvu_settings(init_from, ckpt)
            if found.get("image_size") not in (None, given["image_size"]):
                raise ValueError(f"model.image_size={given['image_size']} but {init_from} was trained with "
                                 f"image_size={found['image_size']} (set data.image_size={found['image_size']})")
            sources = [(str(init_from), found)]
        asked = {k: (None if isinstance(given[k], dict) and not given[k] else given[k]) for k in cls.ARCH_DEFAULTS}
        return resolve_settings(asked, sources, cls.ARCH_DEFAULTS)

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
        self.log("train/loss", total / T, on_step=True, on_epoch=True, prog_bar=True, batch_size=B, sync_dist=True)
        self._update_metrics("train", last, target[:, -1])

    def _eval(self, batch: dict, stage: str) -> torch.Tensor:
        beliefs, _ = self.bvu(batch["frames"], batch["delta"])
        target = batch["accum_map"]
        loss = F.mse_loss(beliefs, target)
        self.log(f"{stage}/loss", loss, on_epoch=True, prog_bar=stage == "val", batch_size=beliefs.shape[0],
                 sync_dist=True)
        self._update_metrics(stage, beliefs[:, -1], target[:, -1])
        self._update_map_metrics(stage, beliefs[:, -1], target[:, -1])
        return beliefs

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "test")

    def predict_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        return self.bvu(batch["frames"], batch["delta"])[0]
