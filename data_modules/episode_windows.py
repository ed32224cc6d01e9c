"""Fixed windows of T steps from simulator episodes, for the BVU (per-frame and recurrent) and the ESMN fine-tune.

A batch (B windows, T steps, S = image_size, N = map cells):

===============  ===================  =============================================================================
key              shape, dtype         meaning
===============  ===================  =============================================================================
frames           (B,T,3,S,S) float32  RGB in [-1, 1] (cv2.INTER_AREA resize when the stored size differs from S)
delta            (B,T,3) float32      egomotion (dx, dy, dtheta) of step t in the frame of t-1; delta[:, 0] = 0
local_map        (B,T,N,N) float32    current-step GT free fraction in [0, 1]
accum_map        (B,T,N,N) float32    GT free fraction accumulated since the window start (``window_accum``)
pose             (B,T,3) float32      true poses relative to the window's first pose (geometry.relative)
place_label      (B,T) int64          decal id seen at each step, -1 if none (or not stored)
episode_idx      (B,) int64           index of the episode in its split (manifest order)
start            (B,) int64           first step of the window in the episode
===============  ===================  =============================================================================

``window > 1``: windows start at the episode's stored ``window_starts`` (the generator's fixed windows), and
``accum_map`` is ``window_accum[w, :T]``. ``window == 1`` (per-frame pretraining): every step of every episode is
one sample and ``accum_map == local_map``.
"""
from __future__ import annotations

from pathlib import Path
from typing import Literal

import lightning as L
import numpy as np
import torch
from torch.utils.data import Dataset

from data_modules._common import (EpisodeDataModuleBase, EpisodeStore, check_loader_settings, decode_index,
                                  frames_to_tensor, maps_to_tensor, split_episodes)
from esm_lit.episodes import EpisodeError
from esm_lit.geometry import relative

EGOMOTION_ARRAYS = {"measured": "delta_measured", "true": "delta"}


class EpisodeWindowDataset(Dataset):
    """Windows (episode, start) of one split; see the module docstring for the sample keys (without B)."""

    def __init__(self, root: Path, split: str, window: int, image_size: int, egomotion: str):
        if egomotion not in EGOMOTION_ARRAYS:
            raise ValueError(f"data.egomotion must be one of {sorted(EGOMOTION_ARRAYS)}, got {egomotion!r}")
        if window < 1:
            raise ValueError(f"data.window must be >= 1, got {window}")
        folders, metas = split_episodes(root, split)
        self.store = EpisodeStore(folders, metas)
        self.window, self.image_size, self.delta_name = int(window), int(image_size), EGOMOTION_ARRAYS[egomotion]
        self.index: list[tuple[int, int, int]] = []  # (episode, start step, window row or -1)
        for e, (folder, meta) in enumerate(zip(folders, metas)):
            if window == 1:
                self.index += [(e, t, -1) for t in range(meta["n_steps"])]
                continue
            if "window_starts" not in meta["arrays"]:
                raise EpisodeError(f"{folder}: episode lacks window_starts/window_accum, needed for window={window} "
                                   f"(regenerate it with `esm-lit generate`)")
            k = meta["arrays"]["window_accum"]["shape"][1]
            if window > k:
                raise EpisodeError(f"{folder}: data.window={window} is longer than the stored window_accum "
                                   f"(k={k} steps)")
            starts = self.store.arrays(e)["window_starts"]  # verified: within [0, n_steps - k]
            self.index += [(e, int(s), w) for w, s in enumerate(starts)]
        if not self.index:
            raise EpisodeError(f"{root / split}: split {split!r} has no windows of {window} steps")

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, k: int) -> dict[str, torch.Tensor]:
        _, i = decode_index(k, len(self.index))
        e, s, w = self.index[i]
        a = self.store.arrays(e)
        sl = slice(s, s + self.window)
        delta = np.array(a[self.delta_name][sl], dtype=np.float32)
        delta[0] = 0.0
        pose = relative(a["pose"][s], a["pose"][sl]).astype(np.float32)
        local = maps_to_tensor(a["local_map"][sl])
        accum = local.clone() if w < 0 else maps_to_tensor(a["window_accum"][w, :self.window])
        if "place_label" in a:
            label = torch.from_numpy(np.asarray(a["place_label"][sl], dtype=np.int64))
        else:
            label = torch.full((self.window,), -1, dtype=torch.long)
        return {"frames": frames_to_tensor(a["frames"][sl], self.image_size), "delta": torch.from_numpy(delta),
                "local_map": local, "accum_map": accum, "pose": torch.from_numpy(pose), "place_label": label,
                "episode_idx": torch.tensor(e, dtype=torch.long), "start": torch.tensor(s, dtype=torch.long)}


class EpisodeWindowDataModule(EpisodeDataModuleBase, L.LightningDataModule):
    """Windows of ``window`` steps from ``<root>/<split>/`` episodes; train/val/test are the manifest's splits.

    root: dataset folder with manifest.json. window: steps per sample (1 = per-frame mode). egomotion: which delta
    the model sees ("measured" = delta_measured, "true" = delta). image_size: side S of the frames fed to the model.
    seed: shuffling seed (the order is a function of seed and epoch only).
    """

    def __init__(self, root: str | None = None, window: int = 32, batch_size: int = 8, num_workers: int = 0,
                 seed: int = 0, egomotion: Literal["measured", "true"] = "measured", image_size: int = 64,
                 train_split: str | None = "train", val_split: str | None = "val", test_split: str | None = "test",
                 predict_split: str | None = "test"):
        super().__init__()
        check_loader_settings(batch_size, num_workers)
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise ValueError(f"data.window={window!r}: must be an integer >= 1")
        self.save_hyperparameters()  # saved in checkpoints: a resume with other data settings is refused
        self.root, self.window, self.batch_size, self.num_workers = root, window, batch_size, num_workers
        self.seed, self.egomotion, self.image_size = seed, egomotion, image_size
        self.splits = {"train": train_split, "val": val_split, "test": test_split, "predict": predict_split}
        self._datasets: dict[str, Dataset] = {}

    def make_dataset(self, split: str, train: bool) -> EpisodeWindowDataset:
        return EpisodeWindowDataset(self.root, split, self.window, self.image_size, self.egomotion)
