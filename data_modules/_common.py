"""Shared pieces of the episode DataModules: dataset roots, episode stores, samplers, loaders, tensor conversion.

* ``split_episodes(root, split)`` lists a split's episode folders and checks that every episode's world belongs to
  that split in the manifest (so no world leaks between train/val/test).
* ``split_episodes`` verifies every episode of the split once per process (``esm_lit.episodes.verify_episode``:
  CRC-32 of every array, meta fields, the array contract), so a corrupted or malformed episode is an EpisodeError
  naming it before any training step.
* ``EpisodeStore`` opens episodes lazily (memory-mapped) in whichever process reads them; it pickles without its
  maps (DataLoader workers open their own) but with the parent's verification records, so a worker re-verifies
  only an episode whose files changed since.
* ``EpochSampler`` is a ``DistributedSampler`` (so Lightning never swaps it out under DDP): the order is a function
  of (seed, epoch) only, and it yields ``epoch * n + i`` so datasets can seed per-epoch sampling (triplets) without
  shared state between workers.
* ``ResumableDataLoader`` has ``state_dict``/``load_state_dict``: Lightning stores how many batches of the current
  epoch were consumed, and a resumed run skips exactly those, so a mid-epoch resume sees the same batches.
"""
from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, Dataset, DistributedSampler

from esm_lit.episodes import EpisodeError, episode_dirs, read_episode, read_manifest
from esm_lit.episodes.format import trust_verified, verified_keys, verify_episode


def check_root(root: str | os.PathLike | None, key: str = "data.root") -> Path:
    """The dataset folder as a Path; EpisodeError naming it (and the config key) when missing or without manifest."""
    if root is None or str(root) in ("", "???"):
        raise EpisodeError(f"{key} is not set: give the dataset folder made by `esm-lit generate` ({key}=PATH)")
    path = Path(root).expanduser()
    if not path.is_dir():
        raise EpisodeError(f"{path}: dataset folder does not exist ({key}); make it with `esm-lit generate`")
    read_manifest(path)  # raises naming <root>/manifest.json
    return path


def split_episodes(root: Path, split: str) -> tuple[list[Path], list[dict[str, Any]]]:
    """Episode folders and metas of one split, every episode verified (once per process and file identity);
    EpisodeError naming the episode if one is corrupted or malformed, or its world is not in ``split``."""
    manifest = read_manifest(root)
    folders = episode_dirs(root, split)
    metas = [verify_episode(f) for f in folders]
    worlds = manifest["worlds"]
    for folder, meta in zip(folders, metas):
        name = meta.get("world", {}).get("name")
        in_split = worlds.get(name, {}).get("split")
        if in_split != split:
            raise EpisodeError(f"{folder}: world {name!r} belongs to split {in_split!r} in the manifest, "
                               f"but the episode is listed under {split!r}")
    return folders, metas


class EpisodeStore:
    """Lazily memory-mapped episodes, one cache per process. ``arrays(i)`` -> {name: read-only ndarray}."""

    def __init__(self, folders: list[Path], metas: list[dict[str, Any]] | None = None):
        """folders: episode folders; metas: ignored (kept for callers that pass them), every episode's verified
        meta.json is used (no cost for episodes that ``split_episodes`` verified in this process)."""
        self.folders = list(folders)
        self.metas = [verify_episode(f) for f in self.folders]
        self._cache: dict[int, dict[str, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.folders)

    def has(self, i: int, name: str) -> bool:
        return name in self.metas[i]["arrays"]

    def arrays(self, i: int) -> dict[str, np.ndarray]:
        if i not in self._cache:
            self._cache[i] = read_episode(self.folders[i], names=list(self.metas[i]["arrays"]), mmap=True).arrays
        return self._cache[i]

    def require(self, names: tuple[str, ...], why: str) -> None:
        """EpisodeError naming the first episode that lacks one of ``names``."""
        for folder, meta in zip(self.folders, self.metas):
            missing = [n for n in names if n not in meta["arrays"]]
            if missing:
                raise EpisodeError(f"{folder}: episode lacks {missing} ({why}); regenerate it with "
                                   f"`esm-lit generate`")

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_cache"] = {}
        state["_verified"] = verified_keys(self.folders)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        trust_verified(state.pop("_verified", {}))
        self.__dict__.update(state)


def frames_to_tensor(frames: np.ndarray, size: int) -> torch.Tensor:
    """uint8 RGB frames (T, H, W, 3) -> float32 (T, 3, size, size) in [-1, 1]; cv2.INTER_AREA when resizing."""
    if frames.shape[1:3] != (size, size):
        frames = np.stack([cv2.resize(np.asarray(f), (size, size), interpolation=cv2.INTER_AREA) for f in frames])
    t = torch.from_numpy(np.array(frames)).permute(0, 3, 1, 2).float()
    return t.div_(127.5).sub_(1.0)


def maps_to_tensor(maps: np.ndarray) -> torch.Tensor:
    """uint8 free-fraction maps (..., N, N) x255 -> float32 in [0, 1]."""
    return torch.from_numpy(np.array(maps)).float().div_(255.0)


def worker_init_fn(worker_id: int) -> None:
    """DataLoader worker setup: no OpenCV threads, one torch thread, numpy/random seeded from torch's worker seed."""
    cv2.setNumThreads(0)
    torch.set_num_threads(1)
    seed = torch.initial_seed() % 2**32
    np.random.seed(seed)
    random.seed(seed)


class EpochSampler(DistributedSampler):
    """Deterministic order from (seed, epoch); yields ``epoch * len(dataset) + index``; DDP-aware.

    Replicas and rank come from ``torch.distributed`` when it is initialised (one replica otherwise). ``skip(epoch,
    n)`` drops the first ``n`` indices of that epoch once (mid-epoch resume).
    """

    def __init__(self, dataset: Dataset, shuffle: bool, seed: int = 0):
        if dist.is_available() and dist.is_initialized():
            replicas, rank = dist.get_world_size(), dist.get_rank()
        else:
            replicas, rank = 1, 0
        super().__init__(dataset, num_replicas=replicas, rank=rank, shuffle=shuffle, seed=seed, drop_last=False)
        self._skip: tuple[int, int] | None = None

    def skip(self, epoch: int, n: int) -> None:
        self._skip = (int(epoch), int(n))

    def __iter__(self):
        n = len(self.dataset)
        order = list(super().__iter__())
        if self._skip is not None:
            if self._skip[0] == self.epoch:
                order = order[self._skip[1]:]
            self._skip = None
        return iter([self.epoch * n + i for i in order])


def decode_index(k: int, n: int) -> tuple[int, int]:
    """``EpochSampler`` index -> (epoch, dataset index)."""
    return int(k) // n, int(k) % n


class ResumableDataLoader(DataLoader):
    """A DataLoader whose position within an epoch survives a checkpoint (Lightning's ``_Stateful`` protocol).

    progress: () -> (epoch, batches of that epoch already consumed by the training loop).
    """

    def __init__(self, *args: Any, progress: Callable[[], tuple[int, int]] | None = None, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.progress = progress

    def state_dict(self) -> dict[str, int]:
        epoch, done = self.progress() if self.progress is not None else (0, 0)
        return {"epoch": int(epoch), "batches_done": int(done)}

    def load_state_dict(self, state: dict[str, int]) -> None:
        if isinstance(self.sampler, EpochSampler) and self.batch_size:
            self.sampler.skip(state["epoch"], state["batches_done"] * self.batch_size)


def trainer_progress(datamodule: Any) -> Callable[[], tuple[int, int]]:
    """(current epoch, training batches processed in it) of the datamodule's trainer, for ResumableDataLoader."""
    def progress() -> tuple[int, int]:
        trainer = datamodule.trainer
        if trainer is None:
            return 0, 0
        return trainer.current_epoch, trainer.fit_loop.epoch_loop.batch_progress.current.processed
    return progress


def check_loader_settings(batch_size: Any, num_workers: Any) -> None:
    """ValueError naming ``data.batch_size`` (an integer >= 1) or ``data.num_workers`` (an integer >= 0)."""
    for key, value, low in (("batch_size", batch_size, 1), ("num_workers", num_workers, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"data.{key}={value!r}: must be an integer >= {low}")


def _validating(datamodule: Any) -> bool:
    """Whether the datamodule's trainer runs ``trainer.validate`` (not fit, not outside a trainer)."""
    trainer = getattr(datamodule, "trainer", None)
    return trainer is not None and getattr(trainer.state.fn, "value", None) == "validate"


class EpisodeDataModuleBase:
    """Mixin for the episode LightningDataModules: split datasets and the four loaders.

    Subclasses set ``self.root``, ``self.batch_size``, ``self.num_workers``, ``self.seed``, ``self.splits``
    ({stage: split name or None}) and implement ``make_dataset(split, train: bool) -> Dataset``. A stage whose split
    is None has no loader (an EpisodeError when asked for one), except validation outside ``trainer.validate``
    (fitting, or a loader asked for directly): no validation, ``[]``.
    """

    _datasets: dict[str, Dataset]

    def setup(self, stage: str | None = None) -> None:
        self.root = check_root(self.root)
        wanted = {"fit": ("train", "val"), "validate": ("val",), "test": ("test",), "predict": ("predict",)}
        for role in (wanted.get(stage, ("train", "val", "test")) if stage else ("train", "val", "test")):
            split = self.splits.get(role)
            if split is not None and role not in self._datasets:
                self._datasets[role] = self.make_dataset(split, train=(role == "train"))

    def dataset(self, role: str) -> Dataset:
        if role not in self._datasets:
            split = self.splits.get(role)
            if split is None:
                raise EpisodeError(f"{self.root}: no {role} split configured for {type(self).__name__}")
            self.root = check_root(self.root)
            self._datasets[role] = self.make_dataset(split, train=(role == "train"))
        return self._datasets[role]

    def _loader(self, role: str) -> DataLoader:
        ds = self.dataset(role)
        train = role == "train"
        kwargs = dict(batch_size=self.batch_size, sampler=EpochSampler(ds, shuffle=train, seed=self.seed),
                      num_workers=self.num_workers, worker_init_fn=worker_init_fn,
                      persistent_workers=self.num_workers > 0, collate_fn=getattr(self, "collate_fn", None),
                      # own generator: creating an iterator must not draw from the global torch RNG (exact resume)
                      generator=torch.Generator().manual_seed(self.seed))
        if train:
            return ResumableDataLoader(ds, progress=trainer_progress(self), **kwargs)
        return DataLoader(ds, **kwargs)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train")

    def val_dataloader(self) -> DataLoader | list:
        """The val split's loader; none (``[]``: Lightning skips validation) with ``val_split=null``, except in
        ``trainer.validate`` (``esm-lit validate``), where a missing val split is an EpisodeError."""
        if self.splits.get("val") is None and not _validating(self):
            return []
        return self._loader("val")

    def test_dataloader(self) -> DataLoader:
        return self._loader("test")

    def predict_dataloader(self) -> DataLoader:
        return self._loader("predict")
