"""Triplets (anchor, positive, negative) of single views for pretraining the Place Unit.

A batch: ``anchor``, ``positive``, ``negative`` (B,3,S,S) float32 in [-1, 1], plus ``anchor_idx``/``positive_idx``/
``negative_idx`` (B,2) int64 = (episode index in the split, step) so every triplet can be checked against the poses.

Sampling, within the anchor's world (all episodes of that world in the split):

* positive: a view whose position is within ``r_pos`` metres of the anchor's (any heading, or within
  ``max_heading_deg`` degrees of the anchor's heading when given: views that share their field of view), not the
  anchor itself, and at least ``min_time_gap`` steps away when it comes from the same episode;
* negative: a view farther than ``r_neg`` metres; when ``digits_negative`` and the anchor sees a decal
  (place_label >= 0), the negative must see a different one (or none). ``hard_negatives``: only negatives within
  ``r_neg + hard_band`` metres (the nearest wrong places), when the world has any; ``hard_fraction`` < 1 draws
  that share of the triplets from the band and the rest from every negative.

``n_negatives`` > 1: each sample carries that many negatives (``negative`` (K,3,S,S), ``negative_idx`` (K,2), drawn
with replacement), and ``PlaceUnitSystem`` trains on the one nearest the anchor in embedding space (online
hard-negative mining).

``augment`` (training only): each of the three views is mirrored left-right with probability 1/2 (from the same
seeded generator), so the embedding cannot rely on which side of the corridor a wall is on.

Anchors without a valid positive or negative are left out. Training draws fresh positives/negatives every epoch
from (seed, epoch, index); val/test triplets depend on (seed, index) only.
"""
from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np
import torch
from scipy.spatial import cKDTree
from torch.utils.data import Dataset

from data_modules._common import (EpisodeDataModuleBase, EpisodeStore, check_loader_settings, decode_index,
                                  frames_to_tensor, split_episodes)
from esm_lit.episodes import EpisodeError
from esm_lit.geometry import wrap_angle


class TripletDataset(Dataset):
    """Triplets of one split; positions and labels are loaded at construction, frames lazily."""

    def __init__(self, root: Path, split: str, r_pos: float, r_neg: float, image_size: int, seed: int,
                 train: bool, digits_negative: bool = True, hard_negatives: bool = False, hard_band: float = 2.0,
                 min_time_gap: int = 5, max_heading_deg: float | None = None, hard_fraction: float = 1.0,
                 augment: bool = False, n_negatives: int = 1):
        if not 0 < r_pos <= r_neg:
            raise ValueError(f"data.r_pos ({r_pos}) must be > 0 and <= data.r_neg ({r_neg})")
        if max_heading_deg is not None and not 0 < max_heading_deg <= 180:
            raise ValueError(f"data.max_heading_deg ({max_heading_deg}) must be in (0, 180] or null")
        if int(n_negatives) < 1:
            raise ValueError(f"data.n_negatives ({n_negatives}) must be >= 1")
        if not 0 <= hard_fraction <= 1:
            raise ValueError(f"data.hard_fraction ({hard_fraction}) must be in [0, 1]")
        folders, metas = split_episodes(root, split)
        self.store = EpisodeStore(folders, metas)
        self.image_size, self.seed, self.train = int(image_size), int(seed), bool(train)
        self.r_pos, self.r_neg, self.hard_band = float(r_pos), float(r_neg), float(hard_band)
        self.digits_negative, self.hard_negatives = bool(digits_negative), bool(hard_negatives)
        self.hard_fraction, self.augment = float(hard_fraction), bool(augment) and bool(train)
        self.n_negatives = int(n_negatives)
        ep, step, xy, yaw, label, world = [], [], [], [], [], []
        world_ids: dict[str, int] = {}
        for e, folder in enumerate(folders):
            a = self.store.arrays(e)
            T = a["pose"].shape[0]
            ep.append(np.full(T, e))
            step.append(np.arange(T))
            xy.append(np.asarray(a["pose"][:, :2], dtype=np.float64))
            yaw.append(np.asarray(a["pose"][:, 2], dtype=np.float64))
            label.append(np.asarray(a["place_label"], dtype=np.int64) if "place_label" in a else np.full(T, -1))
            world.append(np.full(T, world_ids.setdefault(metas[e]["world"]["name"], len(world_ids))))
        self.ep, self.step, self.xy = np.concatenate(ep), np.concatenate(step), np.concatenate(xy)
        self.yaw, self.label, world = np.concatenate(yaw), np.concatenate(label), np.concatenate(world)
        self.pools: list[np.ndarray] = []      # per world: global frame ids
        self.positives: list[np.ndarray] = []  # per anchor: candidate frame ids
        self.anchor_pool: list[int] = []
        anchors: list[int] = []
        for w in np.unique(world):
            pool = np.flatnonzero(world == w)
            tree = cKDTree(self.xy[pool])
            for j, near in zip(pool, tree.query_ball_point(self.xy[pool], r=self.r_pos)):
                cand = pool[np.asarray(near, dtype=np.int64)]
                cand = cand[(self.ep[cand] != self.ep[j]) | (np.abs(self.step[cand] - self.step[j]) >= min_time_gap)]
                if max_heading_deg is not None:
                    cand = cand[np.abs(wrap_angle(self.yaw[cand] - self.yaw[j])) <= np.deg2rad(max_heading_deg)]
                if cand.size and self._negatives(j, pool).size:
                    anchors.append(j)
                    self.positives.append(cand)
                    self.anchor_pool.append(len(self.pools))
            self.pools.append(pool)
        self.anchors = np.asarray(anchors, dtype=np.int64)
        if not self.anchors.size:
            raise EpisodeError(f"{root / split}: no anchor has a positive within r_pos={r_pos} m (>= {min_time_gap} "
                               f"steps apart) and a negative beyond r_neg={r_neg} m")

    def _negatives(self, j: int, pool: np.ndarray, hard: bool | None = None) -> np.ndarray:
        """Negative candidates of anchor ``j``; ``hard`` (default ``hard_negatives``): only the band's, if any."""
        d = np.hypot(*(self.xy[pool] - self.xy[j]).T)
        ok = d > self.r_neg
        if self.digits_negative and self.label[j] >= 0:
            ok &= self.label[pool] != self.label[j]
        if self.hard_negatives if hard is None else hard:
            band = ok & (d <= self.r_neg + self.hard_band)
            if band.any():
                ok = band
        return pool[ok]

    def __len__(self) -> int:
        return len(self.anchors)

    def triplet(self, k: int) -> tuple[int, int, int]:
        """Global frame ids (anchor, positive, first negative) of sample ``k`` (an EpochSampler index)."""
        return self._draw(k)[0][:3]

    def _draw(self, k: int) -> tuple[tuple[int, ...], np.ndarray]:
        """Frame ids (anchor, positive, negative_1..K) of sample ``k`` and which of them to mirror, (2 + K,) bool."""
        epoch, i = decode_index(k, len(self.anchors))
        rng = np.random.default_rng([self.seed, epoch if self.train else 0, i])
        j = int(self.anchors[i])
        pos = self.positives[i]
        hard = self.hard_negatives and (self.hard_fraction >= 1.0 or rng.random() < self.hard_fraction)
        neg = self._negatives(j, self.pools[self.anchor_pool[i]], hard)
        ids = (j, int(pos[rng.integers(pos.size)]), int(neg[rng.integers(neg.size)]))
        if self.n_negatives > 1:
            ids += tuple(int(g) for g in neg[rng.integers(neg.size, size=self.n_negatives - 1)])
        flip = rng.random(len(ids)) < 0.5 if self.augment else np.zeros(len(ids), bool)
        return ids, flip

    def _frame(self, g: int) -> torch.Tensor:
        frames = self.store.arrays(int(self.ep[g]))["frames"]
        return frames_to_tensor(frames[int(self.step[g])][None], self.image_size)[0]

    def __getitem__(self, k: int) -> dict[str, torch.Tensor]:
        ids, flip = self._draw(k)
        views = [self._frame(g).flip(-1) if f else self._frame(g) for g, f in zip(ids, flip)]
        where = torch.tensor([[self.ep[g], self.step[g]] for g in ids], dtype=torch.long)
        out = {"anchor": views[0], "positive": views[1], "anchor_idx": where[0], "positive_idx": where[1]}
        if self.n_negatives > 1:
            out["negative"], out["negative_idx"] = torch.stack(views[2:]), where[2:]
        else:
            out["negative"], out["negative_idx"] = views[2], where[2]
        return out


class TripletDataModule(EpisodeDataModuleBase, L.LightningDataModule):
    """Place-Unit triplets from ``<root>/<split>/`` episodes (see the module docstring for the sampling rules)."""

    def __init__(self, root: str | None = None, r_pos: float = 1.0, r_neg: float = 3.0, batch_size: int = 32,
                 digits_negative: bool = True, hard_negatives: bool = False, hard_band: float = 2.0,
                 min_time_gap: int = 5, max_heading_deg: float | None = None, hard_fraction: float = 1.0,
                 augment: bool = False, n_negatives: int = 1, image_size: int = 64, num_workers: int = 0, seed: int = 0,
                 train_split: str | None = "train", val_split: str | None = "val", test_split: str | None = "test",
                 predict_split: str | None = "test"):
        super().__init__()
        check_loader_settings(batch_size, num_workers)
        self.save_hyperparameters()  # saved in checkpoints: a resume with other data settings is refused
        self.root, self.r_pos, self.r_neg, self.batch_size = root, r_pos, r_neg, batch_size
        self.digits_negative, self.hard_negatives, self.hard_band = digits_negative, hard_negatives, hard_band
        self.min_time_gap, self.image_size, self.num_workers, self.seed = min_time_gap, image_size, num_workers, seed
        self.max_heading_deg, self.hard_fraction, self.augment = max_heading_deg, hard_fraction, augment
        self.n_negatives = n_negatives
        self.splits = {"train": train_split, "val": val_split, "test": test_split, "predict": predict_split}
        self._datasets: dict[str, Dataset] = {}

    def make_dataset(self, split: str, train: bool) -> TripletDataset:
        return TripletDataset(self.root, split, self.r_pos, self.r_neg, self.image_size, self.seed, train,
                              self.digits_negative, self.hard_negatives, self.hard_band, self.min_time_gap,
                              self.max_heading_deg, self.hard_fraction, self.augment, self.n_negatives)
