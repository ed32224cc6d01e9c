"""ESMNSystem: the composite Egocentric Spatial Memory Network (HDU + BVU + PU + GU + correction) over long episodes.

Holds the BVU, Place Unit and corrector nn.Modules (never nested LightningModules) built from its settings
(``settings.ESMNSettings``, the keys it takes), optionally loaded from their pretraining checkpoints by state-dict prefix with
strict key checks, each part frozen or not. The step loop is ``core.ESMNCore`` (shared with ``ESMNStream``).

Settings follow the checkpoints: an architecture key (``FOLLOW_KEYS``) left at None (or an empty kwargs dict)
takes the value the part checkpoint was trained with (``checkpoints.bvu_settings`` / ``pu_settings`` /
``corrector_settings``), or the definition's default without one; an explicit value that disagrees with a checkpoint
raises ValueError naming the key. ``lam`` (a setting of the merge, not a weight) is the BVU checkpoint's when
None and may be set to another value (the merge then uses it, not the checkpoint's buffer). The resolved values
are what ``hparams`` (and so an ESMN checkpoint) records.

Batches: ``LongEpisodeDataModule`` (batch size 1): ``frames`` (1,T,3,S,S), ``delta``/``delta_measured`` (1,T,3),
``pose`` (1,T,3) true world poses, ``global_free`` (1,Hg,Wg), ``global_origin`` (1,2), ``global_cell`` (1,).

Fine-tuning: truncated BPTT by manual optimization over ``tbptt_k``-step chunks (BVU state and memory detached
between chunks, one optimizer step per chunk, gradients clipped by hand, loss logged once per batch). The loss at
step t is the L2 between the local belief m_t and the GT of what had been seen by t, cut out at the true pose
(``targets.seen_windows``; episodes generated without ``dataset.maps.global_every`` fall back to the whole
episode's world map, ``targets.world_windows``).
Validation/test: the whole episode without gradients; metrics per stage (val, test), reduced across DDP ranks:

* ``stage/loss``: the training loss over all its steps (mean over episodes);
* ``stage/global_map_mse`` / ``stage/global_map_cor`` / ``stage/global_map_mi`` (bits): the paper-exact map
  metrics (``metrics.MapMSE`` / ``MapCorrelation`` / ``MapMutualInformation``, per-map min-max normalised) of the
  final egocentric global map (memory_size cells) against the GT of what was seen by the last step, cut out at the
  true final pose (Table I's ``gt="seen"``; the whole episode's map when the episode stores no snapshot there);
* ``stage/lc_ap`` (and ``stage/lc_precision_at_full_recall``): loop-closure average precision
  (``metrics.LoopClosurePR``) with Figure 6's protocol: every step where the masks (``radius_m`` on the measured
  positions, ``recent_window``) admit a candidate is scored by its best admissible similarity, labelled positive
  when the recalled step lies within ``label_radius_m`` (1 m) of it on the true poses; pooled over episodes; NaN
  without a positive (1 when every scored step is positive); ``stage/lc_scored`` / ``stage/lc_positives``: counts;
* ``stage/loop_closures``: detections (score >= alpha) per episode.
"""
from __future__ import annotations

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F
from torchmetrics import MeanMetric, SumMetric

from esm_lit.checkpoints import (bvu_settings, corrector_settings, load_prefixed, pu_settings, read_checkpoint,
                                 resolve_settings)
from esm_lit.metrics import LoopClosurePR, MapCorrelation, MapMSE, MapMutualInformation
from esm_lit.models.merge import DEFAULT_LAM
from esm_lit.optim import adam_with_schedule, check_choice, chunk_slices, manual_step
from esm_lit.runtime.core import ESMNCore
from esm_lit.runtime.loop_closure import match_labels
from esm_lit.runtime.parts import build_core, build_parts
from esm_lit.runtime.targets import seen_windows, seen_world_map, world_windows
from esm_lit.settings import ESMN_FOLLOW_KEYS, RUNTIME_KEYS, ESMNSettings
from esm_lit.settings._base import keyword_defaults, takes

PARTS = ("bvu", "place_net", "corrector")
#: settings that follow the part checkpoints when left at None (an architecture the weights were trained with)
FOLLOW_KEYS = ESMN_FOLLOW_KEYS
#: the keys an ESMNSystem leaves unset (None) by default: the FOLLOW_KEYS and ``lam`` (from the BVU checkpoint)
UNSET_KEYS = (*FOLLOW_KEYS, "lam")
#: the paper-exact map metrics of the final global map: log name -> (class, compute() key)
MAP_METRICS = {"global_map_mse": (MapMSE, "mse"), "global_map_cor": (MapCorrelation, "cor"),
               "global_map_mi": (MapMutualInformation, "mi")}


def resolve_part_settings(given: dict, bvu_ckpt=None, pu_ckpt=None, corrector_ckpt=None,
                          files: dict | None = None) -> dict:
    """``FOLLOW_KEYS`` and ``lam`` for an ESMN: ``given`` values (None or {} = unset) checked against, or filled
    from, the part checkpoints (``checkpoints.resolve_settings``), else the definition's defaults
    (``settings.ESMNSettings``); ``lam``: the given one, else the BVU checkpoint's (as saved, None included), else
    the merge's default ``DEFAULT_LAM``. ``files``: path -> the checkpoint's contents when already read
    (``checkpoints.read_checkpoint``), so each file is read once."""
    sources = []
    lam = DEFAULT_LAM
    files = files or {}
    if bvu_ckpt:
        b = bvu_settings(bvu_ckpt, files.get(bvu_ckpt))
        lam = b.pop("lam", lam)  # as saved, None included (a merge's own default)
        sources.append((str(bvu_ckpt), b))
    if pu_ckpt:
        sources.append((str(pu_ckpt), pu_settings(pu_ckpt, files.get(pu_ckpt))))
    if corrector_ckpt:
        sources.append((str(corrector_ckpt), corrector_settings(corrector_ckpt, files.get(corrector_ckpt))))
    unset = {k: (None if isinstance(given.get(k), dict) and not given[k] else given.get(k)) for k in FOLLOW_KEYS}
    defaults = ESMNSettings.defaults()
    out = resolve_settings(unset, sources, {k: defaults[k] for k in FOLLOW_KEYS})
    out["lam"] = given["lam"] if given.get("lam") is not None else lam
    return out


@takes(ESMNSettings, unset=UNSET_KEYS)
class ESMNSystem(L.LightningModule):
    """The composite ESMN. Takes the keys of ``settings.ESMNSettings`` (its groups: the BVU, place unit, memory,
    loop closure, correction, optimiser and the composite's own: part checkpoints and their prefixes, freezing,
    egomotion, TBPTT); the ``FOLLOW_KEYS`` and ``lam`` default to None: from the part checkpoints (module
    docstring). The resolved settings are the hyperparameters (plain types)."""

    #: settings an evaluation may change without retraining (``esm-lit validate|test ckpt_path=... model.radius_m=2``
    #: is honoured, not refused as a clash with the checkpoint): the definition's ``at_eval`` keys (the loop-closure
    #: masks and sequence matching, the memory's write window and size, the correction schedule, the egomotion
    #: source and the evaluation labels)
    EVAL_SETTINGS = ESMNSettings.eval_keys()

    def __init__(self, **settings):
        L.LightningModule.__init__(self)  # not super(): settings._base.takes
        ESMNSettings.check_keys(settings)
        h = {**keyword_defaults(ESMNSettings, UNSET_KEYS), **settings}
        files = {p: read_checkpoint(p) for p in (h["bvu_ckpt"], h["pu_ckpt"], h["corrector_ckpt"]) if p}
        h.update(resolve_part_settings(h, h["bvu_ckpt"], h["pu_ckpt"], h["corrector_ckpt"], files))
        # `model.egomotion=true` on the command line arrives as a YAML boolean (a str field then holds "True")
        h["egomotion"] = check_choice(str(h["egomotion"]).lower(), ("measured", "true"), "egomotion")
        check_choice(h["schedule"], ("none", "step"), "schedule")
        resolved = ESMNSettings.from_dict(h)
        self.save_hyperparameters(resolved.asdict())
        self.automatic_optimization = False
        parts = build_parts(resolved)
        self.bvu, self.place_net, self.corrector = parts["bvu"], parts["place_net"], parts["corrector"]
        for part, ckpt, prefix in (("bvu", resolved.bvu_ckpt, resolved.bvu_prefix),
                                   ("place_net", resolved.pu_ckpt, resolved.pu_prefix),
                                   ("corrector", resolved.corrector_ckpt, resolved.corrector_prefix)):
            if ckpt:
                module = getattr(self, part)
                if module is None:
                    raise ValueError(f"{part} checkpoint {ckpt} given but the composite has no {part} "
                                     f"(set place_net / corrector)")
                # a fixed merge's buffers (e.g. TanhMerge's lambda) are settings: they keep this ESMN's lam
                keep = tuple(f"merge.{n}" for n, _ in module.merge.named_buffers()) if part == "bvu" else ()
                load_prefixed(module, ckpt, prefix, keep=keep, ckpt=files[ckpt])
        self._frozen = [p for p, f in (("bvu", resolved.freeze_bvu), ("place_net", resolved.freeze_pu),
                                       ("corrector", resolved.freeze_corrector)) if f and getattr(self, p) is not None]
        for p in self._frozen:
            getattr(self, p).requires_grad_(False)
        self.core: ESMNCore = build_core(parts, resolved)
        self.train_loss = MeanMetric()
        for stage in ("val", "test"):
            for name, (cls, _) in MAP_METRICS.items():
                setattr(self, f"{stage}_{name}", cls())
            setattr(self, f"{stage}_lc", LoopClosurePR())
            setattr(self, f"{stage}_lc_scored", SumMetric())
            setattr(self, f"{stage}_lc_positives", SumMetric())
            setattr(self, f"{stage}_closures", MeanMetric())
            setattr(self, f"{stage}_loss", MeanMetric())

    def settings(self) -> dict:
        """The runtime settings (``settings.RUNTIME_KEYS``: what ``runtime.parts`` builds from) of the
        hyperparameters."""
        return {k: self.hparams[k] for k in RUNTIME_KEYS}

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

    def _check_batch(self, batch: dict) -> None:
        """One episode per batch, frames of the size the ESMN was built for; ValueError naming the key."""
        if batch["frames"].shape[0] != 1:
            raise ValueError(f"ESMNSystem runs one episode per batch (batch size 1), got {batch['frames'].shape[0]}")
        s = batch["frames"].shape[-1]
        if s != self.hparams.image_size:
            raise ValueError(f"frames are {s} px, the ESMN takes {self.hparams.image_size} px (model.image_size, "
                             f"from its checkpoints when unset): set data.image_size={self.hparams.image_size}")

    def on_train_batch_start(self, batch: dict, batch_idx: int) -> None:
        self._freeze_modes()  # Lightning restores recorded module modes at fit start; re-apply every batch

    def training_step(self, batch: dict, batch_idx: int) -> None:
        opt = self.optimizers()
        sched = self.lr_schedulers()
        frames, delta = batch["frames"], self._delta(batch)
        self._check_batch(batch)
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
        self._check_batch(batch)
        out = self(batch["frames"], self._delta(batch), batch["pose"][0, 0].detach().double().cpu().numpy())
        cell = self.hparams.map_extent / self.hparams.map_size
        local_gt = self._local_targets(batch, cell)
        getattr(self, f"{stage}_loss").update(F.mse_loss(out["local"][0].float(), local_gt.float()))
        self.log(f"{stage}/loss", getattr(self, f"{stage}_loss"), prog_bar=True, batch_size=1)
        T = batch["frames"].shape[1]
        gt = world_windows(seen_world_map(batch, T), batch["pose"][0, -1:], batch["global_origin"][0],
                           float(batch["global_cell"][0]), self.hparams.memory_size, cell)
        pred = out["global"].float()
        for name in MAP_METRICS:
            getattr(self, f"{stage}_{name}").update(pred, gt.to(pred))
        det = self.core.detector
        if det is not None:
            recalled = np.asarray(det.recalled, dtype=np.int64)
            labels = match_labels(batch["pose"][0].detach().double().cpu().numpy(), recalled,
                                  self.hparams.label_radius_m)
            has = recalled >= 0
            if has.any():
                getattr(self, f"{stage}_lc").update(torch.tensor(det.scores, dtype=torch.float64)[has],
                                                    torch.from_numpy(labels[has]))
            getattr(self, f"{stage}_lc_scored").update(float(has.sum()))
            getattr(self, f"{stage}_lc_positives").update(float(labels[has].sum()))
        getattr(self, f"{stage}_closures").update(float(len(out["matches"])))
        self.log(f"{stage}/loop_closures", getattr(self, f"{stage}_closures"), batch_size=1)

    def _eval_epoch_end(self, stage: str) -> None:
        """Log the epoch's map and loop-closure metrics (each computed over every rank's episodes), then reset."""
        for name, (_, key) in MAP_METRICS.items():
            m = getattr(self, f"{stage}_{name}")
            if m.update_called:
                self.log(f"{stage}/{name}", m.compute()[key].float())
            m.reset()
        lc, sc, pos = (getattr(self, f"{stage}_{k}") for k in ("lc", "lc_scored", "lc_positives"))
        if self.core.detector is not None and sc.update_called:
            n, k = float(sc.compute()), float(pos.compute())
            if k == 0:
                ap, pfr = float("nan"), float("nan")  # nothing to find
            elif k == n:
                ap, pfr = 1.0, 1.0  # every scored step is a true closure (the ranking cannot be wrong)
            else:
                r = lc.compute()
                ap, pfr = float(r["average_precision"]), float(r["precision_at_full_recall"])
            self.log(f"{stage}/lc_ap", ap)
            self.log(f"{stage}/lc_precision_at_full_recall", pfr)
            self.log(f"{stage}/lc_scored", n)
            self.log(f"{stage}/lc_positives", k)
        for m in (lc, sc, pos):
            m.reset()

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "test")

    def on_validation_epoch_end(self) -> None:
        self._eval_epoch_end("val")

    def on_test_epoch_end(self) -> None:
        self._eval_epoch_end("test")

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
