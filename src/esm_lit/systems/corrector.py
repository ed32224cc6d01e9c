"""CorrectorSystem: regression training of the Grid Unit's MapCorrector (paper Sec. IV-C).

Training samples are made from long episodes (``LongEpisodeDataModule`` batches, batch size 1) on the fly:

1. loop closures from the true poses: query steps b with an earlier step a within ``radius_m`` and at least
   ``recent_window`` steps older (``metrics.admissible_pairs``); a = the nearest such step;
2. egomotion perturbed with multiplicative noise, ``delta * (1 + noise * N(0, 1))`` per component (15 % default);
3. an oracle BVU (GT current-step local maps accumulated by warping along the egomotion) feeds an egocentric
   ``EgocentricMemory`` of ``global_size`` cells (eq. 5) once along the noisy and once along the true egomotion;
   snapshots of the noisy memory every ``history_every`` steps are the "past integrated global maps";
4. inputs: anchor local map (step b), recalled local map (step a), the last ``history`` snapshots (oldest first,
   the current map last); target: the memory integrated with the true egomotion at step b;
5. the same random rotation (uniform) and scale (``scale_range``) about the agent are applied to every map.

Loss: MSE(corrector(...), target). Metrics (epoch level, reduced across DDP ranks): ``stage/loss``;
``stage/loss_uncorrected``, the same MSE for the uncorrected current map (the last history snapshot); for val and
test also the paper's map metrics (``MapMSE``, ``MapCorrelation``, ``MapMutualInformation``: per-map mat2gray, all
cells) of the corrected map, ``stage/map_mse``, ``/map_cor``, ``/map_mi``, and of the uncorrected map,
``stage/map_mse_uncorrected``, ``/map_cor_uncorrected``, ``/map_mi_uncorrected``, each against the target.
"""
from __future__ import annotations

import math

import lightning as L
import torch
import torch.nn.functional as F
from torchmetrics import MeanMetric

from esm_lit.geometry import warp_map
from esm_lit.metrics.loop_closure_scores import admissible_pairs
from esm_lit.models.corrector import MapCorrector
from esm_lit.models.grid_memory import EgocentricMemory
from esm_lit.optim import adam_with_schedule, check_choice
from esm_lit.settings import CorrectorSystemSettings
from esm_lit.settings._base import takes
from esm_lit.systems.bvu import paper_map_metrics


def perturb_egomotion(delta: torch.Tensor, noise: float, gen: torch.Generator) -> torch.Tensor:
    """(T,3) -> (T,3) with each component scaled by 1 + noise * N(0, 1); row 0 stays 0."""
    eps = torch.randn(delta.shape, generator=gen, dtype=torch.float64).to(delta)
    out = delta * (1.0 + noise * eps)
    out[0] = 0.0
    return out


def integrate_maps(local_maps: torch.Tensor, delta: torch.Tensor, size: int, cell: float,
                   snapshot_steps: set[int]) -> dict[int, torch.Tensor]:
    """Accumulate GT local maps (T,N,N) along ``delta`` (T,3) into an egocentric memory of ``size`` cells.

    The local maps are accumulated as a BVU would (warp the previous accumulation, cell-wise max with the new
    map) and written into the memory's central window (eq. 5). Returns {t: (size, size)} at ``snapshot_steps``.
    """
    N = local_maps.shape[-1]
    mem = EgocentricMemory(channels=1, height=size, width=size, cell=cell, map_channels=1, emb_channels=0)
    acc = torch.zeros(1, N, N)
    out = {}
    last = max(snapshot_steps)
    for t in range(last + 1):
        d = delta[t:t + 1].float()
        acc = torch.maximum(warp_map(acc, d, N * cell), local_maps[t:t + 1])
        mem.move(d)
        mem.write_local(acc)
        if t in snapshot_steps:
            out[t] = mem.global_map()[0].clone()
    return out


def rotate_scale(maps: torch.Tensor, angle: float, scale: float) -> torch.Tensor:
    """Rotate (radians, counter-clockwise on screen) and zoom (scale > 1 enlarges) maps (..., H, W) about their
    centre; bilinear, zero outside."""
    shape = maps.shape
    x = maps.reshape(-1, 1, *shape[-2:])
    c, s = math.cos(angle) / scale, math.sin(angle) / scale
    theta = torch.tensor([[c, -s, 0.0], [s, c, 0.0]], dtype=x.dtype).expand(x.shape[0], 2, 3)
    grid = F.affine_grid(theta, list(x.shape), align_corners=False)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False).reshape(shape)


@takes(CorrectorSystemSettings)
class CorrectorSystem(L.LightningModule):
    """MapCorrector regression on synthetic loop closures of long episodes (see the module docstring). Takes the
    keys of ``settings.CorrectorSystemSettings`` (the MapCorrector's width/depth, the sample making, the
    optimiser)."""

    def __init__(self, **settings):
        L.LightningModule.__init__(self)  # not super(): settings._base.takes
        s = CorrectorSystemSettings.from_dict(settings)
        self.save_hyperparameters(s.asdict())
        check_choice(s.schedule, ("none", "step"), "schedule")
        if (s.global_size - s.map_size) % 2:
            raise ValueError(f"global_size={s.global_size} and map_size={s.map_size} must have the same parity")
        self.corrector = MapCorrector(width=s.width, depth=s.depth)
        for stage in ("train", "val", "test"):
            setattr(self, f"{stage}_uncorrected", MeanMetric())
        for stage in ("val", "test"):
            setattr(self, f"{stage}_maps", paper_map_metrics().clone(prefix=f"{stage}/"))
            setattr(self, f"{stage}_maps_uncorrected", paper_map_metrics().clone(prefix=f"{stage}/",
                                                                                 postfix="_uncorrected"))

    def forward(self, anchor: torch.Tensor, recalled: torch.Tensor, history: torch.Tensor) -> torch.Tensor:
        """anchor, recalled (B,N,N); history (B,S,G,G) oldest first -> corrected global map (B,G,G)."""
        return self.corrector(anchor, recalled, history)

    @torch.no_grad()
    def make_samples(self, batch: dict, gen: torch.Generator) -> dict[str, torch.Tensor] | None:
        """Corrector samples {"anchor", "recalled", "history", "target"} from one long-episode batch (B = 1)."""
        h = self.hparams
        pose = batch["pose"][0].double().cpu()
        T = pose.shape[0]
        ok = admissible_pairs(T, pose, h.recent_window, h.radius_m)
        queries = torch.nonzero(ok.any(0)).reshape(-1)
        if queries.numel() == 0:
            return None
        pick = queries[torch.randint(queries.numel(), (min(h.samples_per_episode, queries.numel()),),
                                     generator=gen)].unique()
        d2 = ((pose[:, None, :2] - pose[None, :, :2]) ** 2).sum(-1)
        local = batch["local_map"][0].float().cpu()
        delta = batch["delta"][0].double().cpu()
        cell = h.map_extent / h.map_size
        steps = {int(b) - k * h.history_every for b in pick for k in range(h.history)}
        steps = {s for s in steps if s >= 0} | {int(b) for b in pick}
        noisy = integrate_maps(local, perturb_egomotion(delta, h.noise, gen), h.global_size, cell, steps)
        true = integrate_maps(local, delta, h.global_size, cell, {int(b) for b in pick})
        out = {"anchor": [], "recalled": [], "history": [], "target": []}
        for b in pick.tolist():
            a = int(torch.argmin(torch.where(ok[:, b], d2[:, b], torch.full_like(d2[:, b], float("inf")))))
            hist = [noisy.get(b - k * h.history_every, torch.zeros(h.global_size, h.global_size))
                    for k in reversed(range(h.history))]
            angle = float(torch.rand((), generator=gen)) * 2 * math.pi if h.rotate else 0.0
            lo, hi = h.scale_range
            scale = lo + (hi - lo) * float(torch.rand((), generator=gen))
            out["anchor"].append(rotate_scale(local[b], angle, scale))
            out["recalled"].append(rotate_scale(local[a], angle, scale))
            out["history"].append(rotate_scale(torch.stack(hist), angle, scale))
            out["target"].append(rotate_scale(true[b], angle, scale))
        return {k: torch.stack(v).to(self.device) for k, v in out.items()}

    def _step(self, batch: dict, stage: str, gen: torch.Generator) -> torch.Tensor | None:
        s = self.make_samples(batch, gen)
        if s is None:
            return None
        pred = self(s["anchor"], s["recalled"], s["history"])
        loss = F.mse_loss(pred, s["target"])
        n = s["target"].shape[0]
        base = getattr(self, f"{stage}_uncorrected")
        base.update(F.mse_loss(s["history"][:, -1], s["target"]))
        self.log(f"{stage}/loss", loss, on_step=stage == "train", on_epoch=True, prog_bar=True, batch_size=n,
                 sync_dist=True)
        self.log(f"{stage}/loss_uncorrected", base, on_step=False, on_epoch=True, batch_size=n, sync_dist=True)
        if stage != "train":
            for suffix, maps in (("", pred), ("_uncorrected", s["history"][:, -1])):
                m = getattr(self, f"{stage}_maps{suffix}")
                m.update(maps.detach(), s["target"])
                self.log_dict(m, on_step=False, on_epoch=True, batch_size=n)
        return loss

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor | None:
        gen = torch.Generator().manual_seed(self.hparams.seed * 1_000_003 + self.global_step)
        return self._step(batch, "train", gen)

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "val", torch.Generator().manual_seed(10_007 + batch_idx))

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._step(batch, "test", torch.Generator().manual_seed(20_011 + batch_idx))

    def configure_optimizers(self):
        h = self.hparams
        return adam_with_schedule(self.parameters(), h.lr, h.betas, h.schedule, h.lr_step_size, h.lr_gamma)
