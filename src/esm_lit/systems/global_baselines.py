"""Training systems of the Table I global-map baselines: LSTM Direct and the feed-forward 3D-CNN (paper IV-C).

Both regress the egocentric global map (forward up, agent at the centre) of ``out_size`` x ``out_size`` cells
spanning ``global_extent`` metres straight from the frames, against the GT world map cut out at the true pose
(``targets.world_windows``). Batches: ``LongEpisodeDataModule`` (batch size 1, whole episodes): ``frames``
(1,T,3,S,S) in [-1, 1], ``pose`` (1,T,3), ``global_free`` (1,Hg,Wg), ``global_origin`` (1,2), ``global_cell`` (1,).

* ``LSTMDirectSystem``: the BVU's 2D-CNN encoder (optionally initialised from a BVU checkpoint) -> LSTM -> FC;
  truncated BPTT over ``tbptt_k``-step chunks of the episode (manual optimization, one step per chunk); the loss
  is the MSE at every step.
* ``CNN3DDirectSystem``: one frame every ``frame_every`` steps (15 in the paper) up to step t, zero-padded to the
  model's ``n_frames``; its capacity is ``capacity_steps(n_frames, frame_every)`` steps, later t are refused
  ("t > model's capacity" in Table I). Each episode gives ``updates_per_episode`` optimizer steps on batches of
  ``samples_per_update`` random t (manual optimization).

Validation/test log ``stage/loss`` (MSE over the episode's steps, resp. over evenly spaced t up to the capacity).
Hyperparameters are plain typed values, so checkpoints load with ``torch.load(weights_only=True)``.
"""
from __future__ import annotations

import lightning as L
import torch
import torch.nn.functional as F

from esm_lit.checkpoints import bvu_settings, load_prefixed, read_checkpoint, resolve_settings
from esm_lit.models import build_mapper
from esm_lit.models.baselines_global import CNN3DDirect, LSTMDirect
from esm_lit.optim import adam_with_schedule, chunk_slices, manual_step
from esm_lit.runtime.targets import world_windows
from esm_lit.settings import BVUSettings


def capacity_steps(n_frames: int, frame_every: int) -> int:
    """Longest episode prefix (steps) whose subsampled frames 0, k, 2k, ... fit ``n_frames``: (n - 1) k + 1."""
    return (int(n_frames) - 1) * int(frame_every) + 1


def subsample_frames(frames: torch.Tensor, t: int, n_frames: int, frame_every: int) -> torch.Tensor:
    """frames (B,T,3,S,S) -> (B,n_frames,3,S,S): frames 0, k, 2k, ... < t, zero-padded after (k = frame_every).

    ValueError when t exceeds the capacity (more subsampled frames than ``n_frames``) or the episode length.
    """
    cap = capacity_steps(n_frames, frame_every)
    if t < 1 or t > frames.shape[1]:
        raise ValueError(f"t={t} must lie in [1, {frames.shape[1]}] (episode length)")
    if t > cap:
        raise ValueError(f"t={t} > model's capacity ({cap} steps = {n_frames} frames, one every {frame_every})")
    x = frames[:, :t:frame_every]
    pad = n_frames - x.shape[1]
    if pad:
        x = torch.cat([x, x.new_zeros(x.shape[0], pad, *x.shape[2:])], 1)
    return x


class _GlobalTargets(L.LightningModule):
    """Shared: GT egocentric global windows and the optimizer."""

    def _targets(self, batch: dict, poses: torch.Tensor) -> torch.Tensor:
        h = self.hparams
        return world_windows(batch["global_free"][0].float(), poses, batch["global_origin"][0],
                             float(batch["global_cell"][0]), h.out_size, h.global_extent / h.out_size)

    @staticmethod
    def _check_batch(batch: dict) -> None:
        if batch["frames"].shape[0] != 1:
            raise ValueError(f"one episode per batch (batch size 1), got {batch['frames'].shape[0]}")

    def configure_optimizers(self):
        h = self.hparams
        return adam_with_schedule(self.parameters(), h.lr, h.betas, h.schedule, h.lr_step_size, h.lr_gamma)


class LSTMDirectSystem(_GlobalTargets):
    """LSTM Direct: frames -> egocentric global map at every step (see the module docstring).

    mapper / image_size / map_size / mapper_kwargs: the BVU mapper whose 2D-CNN encoder is reused
    (``settings.BVUSettings`` names); None (or {}) takes the value ``bvu_ckpt`` was trained with (``BVU_DEFAULTS``,
    the definition's, without one), an explicit value that disagrees with it raises ValueError naming the key
    (the checkpoint is read once); bvu_ckpt: a BVU
    system checkpoint to initialise the encoder from (``bvu.mapper.encoder.`` entries); hidden: LSTM width;
    out_size: G cells; global_extent: metres spanned.
    """

    #: the encoder settings and their built-in defaults (``settings.BVUSettings``')
    BVU_DEFAULTS = {k: BVUSettings.defaults()[k] for k in ("mapper", "image_size", "map_size", "mapper_kwargs")}

    def __init__(self, mapper: str | None = None, image_size: int | None = None, map_size: int | None = None,
                 mapper_kwargs: dict | None = None, bvu_ckpt: str | None = None, hidden: int = 256,
                 out_size: int = 64, global_extent: float = 48.0, tbptt_k: int = 64, grad_clip: float = 1.0,
                 lr: float = 2e-3, betas: tuple[float, float] = (0.5, 0.999), schedule: str = "none",
                 lr_step_size: int = 15000, lr_gamma: float = 0.1):
        super().__init__()
        self.save_hyperparameters()
        self.automatic_optimization = False
        given = {k: (None if isinstance(v, dict) and not v else v) for k, v in
                 dict(mapper=mapper, image_size=image_size, map_size=map_size, mapper_kwargs=mapper_kwargs).items()}
        ckpt = read_checkpoint(bvu_ckpt) if bvu_ckpt else None
        sources = [(str(bvu_ckpt), bvu_settings(bvu_ckpt, ckpt))] if bvu_ckpt else []
        self.hparams.update(resolve_settings(given, sources, self.BVU_DEFAULTS))
        mapper, image_size, map_size, mapper_kwargs = (self.hparams[k] for k in self.BVU_DEFAULTS)

        if mapper not in ("paper", "authors", "small"):
            raise ValueError(f"mapper={mapper!r}: LSTM Direct reuses a 2D-CNN mapper encoder "
                             f"(paper | authors | small)")
        m = build_mapper(mapper, image_size=image_size, map_size=map_size, **(mapper_kwargs or {}))
        if bvu_ckpt:
            load_prefixed(m.encoder, bvu_ckpt, "bvu.mapper.encoder.", ckpt=ckpt)
        self.net = LSTMDirect(m.encoder, hidden=hidden, out_size=out_size, feature_dim=m.feature_dim)

    def forward(self, frames: torch.Tensor, state=None):
        """frames (B,T,3,S,S) -> (maps (B,T,G,G) in [0, 1], LSTM state)."""
        return self.net(frames, state)

    def training_step(self, batch: dict, batch_idx: int) -> None:
        self._check_batch(batch)
        opt, sched = self.optimizers(), self.lr_schedulers()
        frames = batch["frames"]
        target = self._targets(batch, batch["pose"][0]).to(frames.dtype)
        state, total, T = None, frames.new_zeros(()), frames.shape[1]
        for sl in chunk_slices(T, self.hparams.tbptt_k):
            maps, state = self(frames[:, sl], state)
            loss = F.mse_loss(maps[0], target[sl])
            manual_step(self, opt, sched, loss, self.hparams.grad_clip)
            state = tuple(s.detach() for s in state)
            total = total + loss.detach() * (sl.stop - sl.start)
        self.log("train/loss", total / T, on_step=True, on_epoch=True, prog_bar=True, batch_size=1)

    def _eval(self, batch: dict, stage: str) -> None:
        self._check_batch(batch)
        maps, _ = self(batch["frames"])
        loss = F.mse_loss(maps[0], self._targets(batch, batch["pose"][0]).to(maps.dtype))
        self.log(f"{stage}/loss", loss, prog_bar=True, batch_size=1, sync_dist=True)

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "test")


class CNN3DDirectSystem(_GlobalTargets):
    """3D-CNN direct: ``n_frames`` subsampled frames -> egocentric global map at step t (see the module docstring).

    image_size / width / hidden: the CNN3DDirect network; frame_every: subsampling (paper: 15 steps);
    samples_per_update / updates_per_episode: random t per optimizer step / optimizer steps per episode batch;
    eval_points: evenly spaced t of the validation loss; seed: the sampling of t.
    """

    def __init__(self, n_frames: int = 32, frame_every: int = 15, image_size: int = 64, width: int = 16,
                 hidden: int = 256, out_size: int = 64, global_extent: float = 48.0, samples_per_update: int = 8,
                 updates_per_episode: int = 8, eval_points: int = 8, seed: int = 0, lr: float = 2e-3,
                 betas: tuple[float, float] = (0.5, 0.999), schedule: str = "none", lr_step_size: int = 15000,
                 lr_gamma: float = 0.1):
        super().__init__()
        self.save_hyperparameters()
        self.automatic_optimization = False
        if frame_every < 1 or samples_per_update < 1 or updates_per_episode < 1 or eval_points < 1:
            raise ValueError("frame_every, samples_per_update, updates_per_episode and eval_points must be >= 1")
        self.net = CNN3DDirect(n_frames, out_size=out_size, image_size=image_size, width=width, hidden=hidden)

    @property
    def capacity(self) -> int:
        """Longest t (steps) the model can take."""
        return capacity_steps(self.hparams.n_frames, self.hparams.frame_every)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """frames (B,n_frames,3,S,S) (already subsampled and padded) -> maps (B,G,G) in [0, 1]."""
        return self.net(frames)

    def predict_at(self, frames: torch.Tensor, t: int) -> torch.Tensor:
        """frames (1,T,3,S,S) of an episode -> the global map (1,G,G) after its first t steps (t <= capacity)."""
        h = self.hparams
        return self(subsample_frames(frames, t, h.n_frames, h.frame_every))

    def _loss_at(self, batch: dict, ts: list[int]) -> torch.Tensor:
        h = self.hparams
        x = torch.cat([subsample_frames(batch["frames"], t, h.n_frames, h.frame_every) for t in ts])
        target = self._targets(batch, batch["pose"][0, [t - 1 for t in ts]]).to(x.dtype)
        return F.mse_loss(self(x), target)

    def _max_t(self, batch: dict) -> int:
        return min(self.capacity, batch["frames"].shape[1])

    def training_step(self, batch: dict, batch_idx: int) -> None:
        self._check_batch(batch)
        h = self.hparams
        opt, sched = self.optimizers(), self.lr_schedulers()
        gen = torch.Generator().manual_seed(h.seed * 1_000_003 + self.global_step)
        total = 0.0
        for _ in range(h.updates_per_episode):
            ts = (torch.randint(self._max_t(batch), (h.samples_per_update,), generator=gen) + 1).tolist()
            loss = self._loss_at(batch, ts)
            manual_step(self, opt, sched, loss, 0.0)
            total += float(loss.detach())
        self.log("train/loss", total / h.updates_per_episode, on_step=True, on_epoch=True, prog_bar=True,
                 batch_size=1)

    def _eval(self, batch: dict, stage: str) -> None:
        self._check_batch(batch)
        n, top = self.hparams.eval_points, self._max_t(batch)
        ts = sorted({max(1, round(top * (i + 1) / n)) for i in range(n)})
        self.log(f"{stage}/loss", self._loss_at(batch, ts), prog_bar=True, batch_size=1, sync_dist=True)

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "val")

    def test_step(self, batch: dict, batch_idx: int) -> None:
        self._eval(batch, "test")


__all__ = ["LSTMDirectSystem", "CNN3DDirectSystem", "capacity_steps", "subsample_frames"]
