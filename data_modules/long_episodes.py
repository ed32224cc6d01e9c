"""Whole long episodes, one per batch, for the composite ESMN and the global-map evaluation.

A batch (batch size 1, T steps, S = image_size, N = local map cells, Hg x Wg = world map):

================  ====================  ===========================================================================
key               shape, dtype          meaning
================  ====================  ===========================================================================
frames            (1,T,3,S,S) float32   RGB in [-1, 1]
delta             (1,T,3) float32       true egomotion (geometry.py convention), delta[:, 0] = 0
delta_measured    (1,T,3) float32       measured (noisy) egomotion, delta_measured[:, 0] = 0
pose              (1,T,3) float32       true world poses (x, y, theta)
place_label       (1,T) int64           decal id per step, -1 if none
local_map         (1,T,N,N) float32     current-step GT free fraction in [0, 1]
accum_map         (1,T,N,N) float32     (with global_free_at) free fraction seen in the last k steps, frame of t
global_free       (1,Hg,Wg) float32     world-frame GT free fraction over the episode, [0, 1]
global_free_steps (1,K) int64           (optional) steps t_k of global_free_at
global_free_at    (1,K,Hg,Wg) float32   (optional) world-frame GT free fraction seen in steps [0, t_k)
global_origin     (1,2) float64         world (x0, y0) of the global map's top-left corner, metres
global_cell       (1,) float64          global map cell side, metres
episode_idx       (1,) int64            index of the episode in its split
================  ====================  ===========================================================================
"""
from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import Dataset

from data_modules._common import (EpisodeDataModuleBase, EpisodeStore, check_loader_settings, decode_index,
                                  frames_to_tensor, maps_to_tensor, split_episodes)
from esm_lit.episodes import EpisodeError


class LongEpisodeDataset(Dataset):
    """Every episode of one split as one sample (keys of the module docstring without the batch axis)."""

    def __init__(self, root: Path, split: str, image_size: int, max_steps: int | None = None):
        folders, metas = split_episodes(root, split)
        self.store = EpisodeStore(folders, metas)
        self.store.require(("global_free",), "the global-map evaluation needs the world-frame GT")
        for folder, meta in zip(folders, metas):
            gm = meta.get("global_map") or {}
            if "origin" not in gm or "cell_m" not in gm:
                raise EpisodeError(f"{folder / 'meta.json'}: global_map.origin / global_map.cell_m missing")
        if not folders:
            raise EpisodeError(f"{root / split}: split {split!r} has no episodes")
        self.image_size, self.max_steps = int(image_size), max_steps

    def __len__(self) -> int:
        return len(self.store)

    def __getitem__(self, k: int) -> dict[str, torch.Tensor]:
        _, e = decode_index(k, len(self.store))
        a = self.store.arrays(e)
        gm = self.store.metas[e]["global_map"]
        sl = slice(0, self.max_steps)
        out = {"frames": frames_to_tensor(a["frames"][sl], self.image_size)}
        for name in ("delta", "delta_measured"):
            d = np.array(a[name][sl], dtype=np.float32)
            d[0] = 0.0
            out[name] = torch.from_numpy(d)
        out["pose"] = torch.from_numpy(np.asarray(a["pose"][sl], dtype=np.float32))
        T = out["pose"].shape[0]
        out["place_label"] = (torch.from_numpy(np.asarray(a["place_label"][sl], dtype=np.int64))
                              if "place_label" in a else torch.full((T,), -1, dtype=torch.long))
        out["local_map"] = maps_to_tensor(a["local_map"][sl])
        if "global_free_at" in a and "global_free_steps" in a:
            out["accum_map"] = maps_to_tensor(a["accum_map"][sl])
        out["global_free"] = maps_to_tensor(a["global_free"])
        if "global_free_at" in a and "global_free_steps" in a:
            out["global_free_steps"] = torch.from_numpy(np.asarray(a["global_free_steps"], dtype=np.int64))
            out["global_free_at"] = maps_to_tensor(a["global_free_at"])
        out["global_origin"] = torch.tensor(gm["origin"], dtype=torch.float64)
        out["global_cell"] = torch.tensor(float(gm["cell_m"]), dtype=torch.float64)
        out["episode_idx"] = torch.tensor(e, dtype=torch.long)
        return out


class LongEpisodeDataModule(EpisodeDataModuleBase, L.LightningDataModule):
    """Whole episodes of ``split`` (default "test") for validate/test/predict, batch size 1, in manifest order.

    max_steps: cut every episode to its first ``max_steps`` steps (None = whole episodes), for quick runs.
    """

    def __init__(self, root: str | None = None, split: str = "test", image_size: int = 64, num_workers: int = 0,
                 max_steps: int | None = None, seed: int = 0, train_split: str | None = None):
        super().__init__()
        check_loader_settings(1, num_workers)
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1):
            raise ValueError(f"data.max_steps={max_steps!r}: must be an integer >= 1, or null (whole episodes)")
        self.save_hyperparameters()  # saved in checkpoints: a resume with other data settings is refused
        self.root, self.image_size, self.num_workers, self.max_steps = root, image_size, num_workers, max_steps
        self.batch_size, self.seed = 1, seed
        self.splits = {"train": train_split, "val": split, "test": split, "predict": split}
        self._datasets: dict[str, Dataset] = {}

    def make_dataset(self, split: str, train: bool) -> LongEpisodeDataset:
        return LongEpisodeDataset(self.root, split, self.image_size, self.max_steps)
