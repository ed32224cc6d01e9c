"""Tiny in-memory datasets with the DataModule batch contract's keys and shapes, and an analytic ground truth.

Each step sees a random axis-aligned free rectangle (the current-step GT ``local_map``); the camera frame is that
map drawn as an image (so the map is learnable from the frame); the agent does not move (delta = 0), so the GT
accumulated since the window start is the running cell-wise maximum of the local maps.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader, Dataset


def window_sample(rng: np.random.Generator, T: int, S: int, N: int) -> dict[str, torch.Tensor]:
    local = np.zeros((T, N, N), np.float32)
    for t in range(T):
        r0, c0 = rng.integers(0, N // 2, 2)
        h, w = rng.integers(3, N // 2, 2)
        local[t, r0:r0 + h, c0:c0 + w] = 1.0
    loc = torch.from_numpy(local)
    img = F.interpolate(loc.unsqueeze(1), size=(S, S), mode="nearest")
    frames = torch.cat([img * 2 - 1, -(img * 2 - 1), torch.full_like(img, 0.2)], dim=1)
    return {"frames": frames, "delta": torch.zeros(T, 3), "local_map": loc,
            "accum_map": torch.cummax(loc, dim=0).values, "pose": torch.zeros(T, 3),
            "place_label": torch.full((T,), -1, dtype=torch.long), "episode_idx": torch.tensor(0),
            "start": torch.tensor(0)}


class WindowSet(Dataset):
    def __init__(self, n: int = 8, T: int = 8, S: int = 32, N: int = 32, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.items = [window_sample(rng, T, S, N) for _ in range(n)]

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return self.items[i]


def loader(n: int = 8, T: int = 8, S: int = 32, N: int = 32, batch_size: int = 4, seed: int = 0) -> DataLoader:
    return DataLoader(WindowSet(n, T, S, N, seed), batch_size=batch_size, shuffle=False)


#: a small, fast BVU setting for tests (32 px frames, narrow mapper, the paper's merge as ESMNSystem's default)
TINY = dict(mapper="small", merge="tanh", image_size=32, map_size=32, map_extent=7.68,
            mapper_kwargs={"width": 8, "hidden": 32})
#: the smallest BVU the mapper design allows (16 px frames, 16-cell maps: 2 halvings each way); use with
#: ``loader(S=16, N=16)``
MICRO = dict(mapper="small", merge="gated", image_size=16, map_size=16, map_extent=3.84,
             mapper_kwargs={"width": 8, "hidden": 32})


def trainer(tmp_path, **kw):
    import lightning as L
    base = dict(accelerator="cpu", devices=1, logger=False, enable_checkpointing=False, enable_progress_bar=False,
                enable_model_summary=False, default_root_dir=str(tmp_path))
    base.update(kw)
    return L.Trainer(**base)


def fit_train_only(tr, system, train_loader) -> None:
    """``tr.fit`` with no validation on purpose (``tr`` has ``limit_val_batches=0``). The systems define a
    ``validation_step``, so the train loader is passed as the val loader too: Lightning then has a loader and does
    not warn that the step has none, and with ``limit_val_batches=0`` no validation batch is drawn."""
    if tr.limit_val_batches != 0:
        raise ValueError("fit_train_only: build the trainer with limit_val_batches=0")
    tr.fit(system, train_dataloaders=train_loader, val_dataloaders=train_loader)
