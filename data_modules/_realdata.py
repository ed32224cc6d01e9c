"""Shared part of the real-data DataModules: convert the source once into an esm_lit dataset (``prepare_data``),
then serve it with ``EpisodeWindowDataModule``. Splits with no entries are switched off (no loader)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from data_modules.episode_windows import EpisodeWindowDataModule
from esm_lit.episodes import EpisodeError


class ConvertedEpisodeDataModule(EpisodeWindowDataModule):
    """Base: ``source`` (the real-data folder) is converted into ``cache_dir`` by ``convert()``; the parent class
    then reads ``cache_dir`` as its ``root``. ``splits``: {split name: [worlds or areas]}."""

    def __init__(self, source: str | None, cache_dir: str | None, splits: dict[str, list[Any]], **kwargs: Any):
        splits = {k: list(v) for k, v in (splits or {}).items() if v}
        roles = {"train_split": "train", "val_split": "val", "test_split": "test", "predict_split": "test"}
        for key, split in roles.items():
            kwargs.setdefault(key, split if split in splits else None)
        super().__init__(root=cache_dir, **kwargs)
        self.source, self.cache_dir, self.source_splits = source, cache_dir, splits

    def convert(self) -> Path:  # pragma: no cover - abstract
        raise NotImplementedError

    def _check(self) -> None:
        if self.source is None or str(self.source) in ("", "???"):
            raise EpisodeError(f"data.root is not set: give the folder of the {type(self).__name__} source data")
        if self.cache_dir is None or str(self.cache_dir) in ("", "???"):
            raise EpisodeError("data.cache_dir is not set: where the converted episodes go")
        if not Path(self.source).is_dir():
            raise EpisodeError(f"{self.source}: source folder does not exist (data.root)")

    def prepare_data(self) -> None:
        """Convert (or skip finished episodes); runs once per node before ``setup``."""
        self._check()
        self.convert()

    def setup(self, stage: str | None = None) -> None:
        if not (Path(str(self.cache_dir)) / "manifest.json").exists():
            self.prepare_data()  # used outside a Trainer: convert now
        super().setup(stage)
